# Fault tests: real coordinator / worker / CLI processes on 127.0.0.1 (the integration harness)
# under injected faults. Each suite is its own executable, so that suites added beside it build
# and run on their own; every ctest entry carries LABELS faults.

# The worker's disk: a cache on a full filesystem (mounts a tmpfs: needs root), leftovers of a
# killed worker, the --disk-cache-mb bound.
add_executable(tilecast_faults_worker_disk_test
  ../integration/harness.cpp
  worker_disk_test.cpp)
target_include_directories(tilecast_faults_worker_disk_test PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_faults_worker_disk_test PRIVATE
  tilecast::client_lib tilecast::rpc tilecast::wire tilecast::proto tilecast::core tilecast::scene
  tilecast::image_io GTest::gtest_main tilecast::warnings tilecast::opt)
target_compile_definitions(tilecast_faults_worker_disk_test PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
  TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
add_dependencies(tilecast_faults_worker_disk_test tilecast-coordinator tilecast-worker tilecast)
gtest_discover_tests(tilecast_faults_worker_disk_test
  PROPERTIES LABELS faults TIMEOUT 180
  DISCOVERY_TIMEOUT 30)
