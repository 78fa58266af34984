# Fault tests: real tilecast-coordinator / tilecast-worker / tilecast processes on 127.0.0.1,
# killed and restarted on purpose. Every loop is bounded in count and time.

# Coordinator restarts (issue 11): SIGKILL + restart with the same --listen and --data-dir while
# jobs run, clients wait and workers render.
add_executable(tilecast_faults_restart_test
  ${PROJECT_SOURCE_DIR}/tests/integration/harness.cpp
  restart_test.cpp)
target_include_directories(tilecast_faults_restart_test PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_faults_restart_test PRIVATE
  tilecast::client_lib tilecast::rpc tilecast::wire tilecast::proto tilecast::core tilecast::scene
  tilecast::image_io GTest::gtest_main tilecast::warnings tilecast::opt)
target_compile_definitions(tilecast_faults_restart_test PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
  TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
add_dependencies(tilecast_faults_restart_test tilecast-coordinator tilecast-worker tilecast)
gtest_discover_tests(tilecast_faults_restart_test
  PROPERTIES LABELS faults TIMEOUT 120
  DISCOVERY_TIMEOUT 30)
