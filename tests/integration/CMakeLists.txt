# End-to-end tests: real tilecast-coordinator / tilecast-worker / tilecast processes on
# 127.0.0.1 with free ports. Each test bounds every wait and kills its processes on exit.
add_executable(tilecast_integration_tests
  harness.cpp
  render_service_test.cpp
  errors_test.cpp
  metrics_test.cpp)
target_include_directories(tilecast_integration_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_integration_tests PRIVATE
  tilecast::client_lib tilecast::rpc tilecast::wire tilecast::proto tilecast::core tilecast::scene
  tilecast::image_io tilecast::texture_images GTest::gtest_main tilecast::warnings tilecast::opt)
target_compile_definitions(tilecast_integration_tests PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
  TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
add_dependencies(tilecast_integration_tests tilecast-coordinator tilecast-worker tilecast)
gtest_discover_tests(tilecast_integration_tests
  PROPERTIES LABELS integration TIMEOUT 180
  DISCOVERY_TIMEOUT 30)
