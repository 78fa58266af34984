add_executable(core_tests
  camera_test.cpp
  determinism_test.cpp
  float_util_test.cpp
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
# Discovery runs the binary: give it time on a busy machine (and under the sanitizers).
gtest_discover_tests(core_tests PROPERTIES LABELS core DISCOVERY_TIMEOUT 60)

# OpenImageIO loaded on first use: this binary must not link it (worker/image/image_module.h).
add_executable(tilecast_image_module_tests image_module_test.cpp)
target_link_libraries(tilecast_image_module_tests PRIVATE tilecast::core tilecast::image_io
  tilecast::texture_images GTest::gtest_main tilecast::warnings tilecast::opt)
target_include_directories(tilecast_image_module_tests PRIVATE ${PROJECT_SOURCE_DIR})
gtest_discover_tests(tilecast_image_module_tests PROPERTIES LABELS core)
