# Security: authentication, authorization and TLS (auth_*.cpp, tls_*.cpp). The cluster tests run
# real coordinator / worker / CLI processes on 127.0.0.1 with certificates that
# deploy/make-test-ca.sh makes into a temp dir (needs the openssl command).
add_executable(tilecast_security_auth_tests
  ${PROJECT_SOURCE_DIR}/tests/integration/harness.cpp
  auth_module_test.cpp
  auth_cluster_test.cpp
  tls_test.cpp)
target_include_directories(tilecast_security_auth_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_security_auth_tests PRIVATE
  tilecast::coordinator_lib tilecast::client_lib tilecast::rpc tilecast::wire tilecast::proto
  tilecast::core tilecast::scene tilecast::image_io GTest::gtest_main tilecast::warnings
  tilecast::opt)
target_compile_definitions(tilecast_security_auth_tests PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
  TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
add_dependencies(tilecast_security_auth_tests tilecast-coordinator tilecast-worker tilecast)
gtest_discover_tests(tilecast_security_auth_tests
  PROPERTIES LABELS security TIMEOUT 180
  DISCOVERY_TIMEOUT 30)
