# Unit tests of the services' pure logic (scheduler, job life cycle, assembly, scene cache, wire
# conversions, the worker's session): no network, injected time. The worker's render pool and
# scene provider tests run real threads, waiting on events with bounded timeouts; the disk cache
# test writes real files in a temp folder.
add_executable(tilecast_service_tests
  tile_scheduler_test.cpp
  tile_plan_test.cpp
  job_table_test.cpp
  band_assembler_test.cpp
  scene_cache_test.cpp
  wire_test.cpp
  worker_session_test.cpp
  render_pool_test.cpp
  scene_provider_test.cpp
  disk_cache_test.cpp
  tile_trace_test.cpp)
target_link_libraries(tilecast_service_tests PRIVATE nlohmann_json::nlohmann_json
  tilecast::coordinator_logic tilecast::worker_lib tilecast::wire tilecast::core absl::synchronization GTest::gmock GTest::gtest_main tilecast::warnings tilecast::opt)
gtest_discover_tests(tilecast_service_tests
  PROPERTIES LABELS service TIMEOUT 60
  DISCOVERY_TIMEOUT 30)

# The coordinator's job and lease logic through its in-process channel (fake workers, fake
# clock): no sockets beyond the 127.0.0.1:0 listener the coordinator always opens.
add_executable(tilecast_coordinator_tests coordinator_test.cpp job_store_test.cpp
  web_server_test.cpp)
target_include_directories(tilecast_coordinator_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_coordinator_tests PRIVATE
  tilecast::coordinator_lib tilecast::rpc tilecast::proto tilecast::image_io absl::synchronization
  tilecast::web_logic PkgConfig::CPP_HTTPLIB nlohmann_json::nlohmann_json
  GTest::gtest_main tilecast::warnings tilecast::opt)
gtest_discover_tests(tilecast_coordinator_tests
  PROPERTIES LABELS service TIMEOUT 60
  DISCOVERY_TIMEOUT 30)

# The CLI's retry policy (client/retry.h) with a fake clock: no network, no sleeping.
add_executable(tilecast_client_retry_tests retry_test.cpp)
target_include_directories(tilecast_client_retry_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_client_retry_tests PRIVATE
  tilecast::client_retry tilecast::wire GTest::gtest_main tilecast::warnings tilecast::opt)
gtest_discover_tests(tilecast_client_retry_tests
  PROPERTIES LABELS service TIMEOUT 60
  DISCOVERY_TIMEOUT 30)

# The client operations against a scripted fake coordinator on an in-process channel: retries,
# request ids, watch reconnects, fetch resumption, ListJobs pages.
add_executable(tilecast_client_ride_tests client_ride_test.cpp)
target_include_directories(tilecast_client_ride_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_client_ride_tests PRIVATE
  tilecast::client_lib tilecast::wire tilecast::proto absl::synchronization GTest::gtest_main
  tilecast::warnings tilecast::opt)
gtest_discover_tests(tilecast_client_ride_tests
  PROPERTIES LABELS service TIMEOUT 60
  DISCOVERY_TIMEOUT 30)
