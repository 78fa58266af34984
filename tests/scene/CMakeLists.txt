add_executable(scene_tests
  dependencies_test.cpp
  image_texture_scene_test.cpp
  mesh_loading_test.cpp
  mesh_normals_test.cpp
  ply_reader_test.cpp
  sample_scenes_test.cpp
  scene_parsing_test.cpp
  texture_parsing_test.cpp
  validation_test.cpp
)
target_link_libraries(scene_tests PRIVATE tilecast::scene tilecast::texture_images
  OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json
  absl::strings GTest::gtest_main tilecast::warnings tilecast::opt)
# The shipped scenes/ and docs/ of this checkout, and tests/scene/fixtures: every mesh the tests
# read is in the repository (nothing from ../shared).
target_compile_definitions(scene_tests PRIVATE TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(scene_tests PROPERTIES LABELS scene)
