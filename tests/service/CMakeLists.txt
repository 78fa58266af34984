# Unit tests of the coordinator's pure logic (scheduler, job life cycle, assembly): no network,
# injected time. Also the rpc conversions between core types and wire messages.
add_executable(tilecast_service_tests
  tile_scheduler_test.cpp
  job_table_test.cpp
  frame_assembler_test.cpp
  scene_cache_test.cpp
  rpc_util_test.cpp)
target_link_libraries(tilecast_service_tests PRIVATE
  tilecast::coordinator_logic tilecast::worker_lib tilecast::rpc tilecast::core GTest::gtest_main tilecast::warnings tilecast::opt)
gtest_discover_tests(tilecast_service_tests
  PROPERTIES LABELS service TIMEOUT 60
  DISCOVERY_TIMEOUT 30)
