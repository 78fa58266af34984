# Fault and limit tests (ctest label `faults`): real coordinator / worker / CLI processes on
# 127.0.0.1 through the integration harness, killed, starved and flooded on purpose. Every loop
# is bounded in count and time. The soak has the label `soak` instead (one label: a list in
# gtest_discover_tests' PROPERTIES would be split); the ASan tier runs it under LeakSanitizer.
function(tilecast_faults_test target)
  add_executable(${target} ../integration/harness.cpp ${ARGN})
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE
    tilecast::client_lib tilecast::rpc tilecast::wire tilecast::proto tilecast::core
    tilecast::scene tilecast::image_io GTest::gtest_main tilecast::warnings tilecast::opt)
  target_compile_definitions(${target} PRIVATE
    TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
    TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
    TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
  add_dependencies(${target} tilecast-coordinator tilecast-worker tilecast)
endfunction()

tilecast_faults_test(tilecast_faults_limits_test limits_test.cpp)
gtest_discover_tests(tilecast_faults_limits_test
  TEST_FILTER "MemoryBound.*"
  PROPERTIES LABELS faults TIMEOUT 180
  DISCOVERY_TIMEOUT 30)
# COST: ctest starts the costliest tests first; without it the soak (about 170 s under ASan)
# started last in the ASan tier, after the fuzz targets, and ran alone at the end.
gtest_discover_tests(tilecast_faults_limits_test
  TEST_FILTER "Soak.*"
  PROPERTIES LABELS soak TIMEOUT 900 COST 1000
  DISCOVERY_TIMEOUT 30)

# The worker's disk: a cache on a full filesystem (mounts a tmpfs: needs root), leftovers of a
# killed worker, the --disk-cache-mb bound.
tilecast_faults_test(tilecast_faults_worker_disk_test worker_disk_test.cpp)
gtest_discover_tests(tilecast_faults_worker_disk_test
  PROPERTIES LABELS faults TIMEOUT 180
  DISCOVERY_TIMEOUT 30)

# Coordinator restarts: SIGKILL + restart with the same --listen and --data-dir while jobs run,
# clients wait and workers render.
tilecast_faults_test(tilecast_faults_restart_test restart_test.cpp)
gtest_discover_tests(tilecast_faults_restart_test
  PROPERTIES LABELS faults TIMEOUT 120
  DISCOVERY_TIMEOUT 30)
