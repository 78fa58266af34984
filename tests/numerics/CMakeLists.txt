# The numerics suite: the renderer core at the extremes of scale, position, direction, geometry
# and image size, each case checked against an independent expectation (docs/numerics.md).
add_executable(numerics_tests
  accel_options_test.cpp
  degenerate_input_test.cpp
  far_shading_test.cpp
  image_tile_test.cpp
  quality_presets_test.cpp
  scale_translation_test.cpp
  sphere_precision_test.cpp
  watertight_test.cpp
)
target_link_libraries(numerics_tests PRIVATE tilecast::core GTest::gmock GTest::gtest_main
  tilecast::warnings tilecast::opt)
gtest_discover_tests(numerics_tests PROPERTIES LABELS numerics DISCOVERY_TIMEOUT 60)
