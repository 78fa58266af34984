add_executable(core_tests
  camera_test.cpp
  determinism_test.cpp
  render_settings_test.cpp
  image_io_test.cpp
  image_texture_test.cpp
  instancing_test.cpp
  intersection_test.cpp
  pixel_filter_test.cpp
  radiometry_test.cpp
  shading_test.cpp
  texture_test.cpp
  tile_codec_test.cpp
)
target_link_libraries(core_tests PRIVATE tilecast::core tilecast::image_io tilecast::texture_images
  OpenImageIO::OpenImageIO GTest::gtest_main
  tilecast::warnings tilecast::opt)
# Discovery runs the binary (OpenImageIO plug-ins load at start): give it time on a busy machine.
gtest_discover_tests(core_tests PROPERTIES LABELS core DISCOVERY_TIMEOUT 60)
