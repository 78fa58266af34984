# Security tests: confinement of bundle and scene paths and limits from real bytes
# (confinement_*.cpp), leases against forged results (leases_test.cpp), authentication,
# authorization and TLS (auth_*.cpp, tls_*.cpp). Real coordinator / worker / CLI processes on
# 127.0.0.1 through the integration harness where the fault is end to end; the TLS tests make
# their certificates with deploy/make-test-ca.sh into a temp dir (needs the openssl command).
add_executable(tilecast_security_tests
  ../integration/harness.cpp
  auth_cluster_test.cpp
  auth_module_test.cpp
  confinement_bundle_path_test.cpp
  confinement_scene_test.cpp
  confinement_submit_test.cpp
  confinement_worker_cache_test.cpp
  leases_test.cpp
  tls_test.cpp)
target_include_directories(tilecast_security_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_security_tests PRIVATE
  tilecast::coordinator_lib tilecast::client_lib tilecast::coordinator_logic tilecast::worker_lib
  tilecast::rpc tilecast::wire tilecast::proto tilecast::core tilecast::scene tilecast::image_io
  tilecast::types nlohmann_json::nlohmann_json GTest::gtest_main tilecast::warnings tilecast::opt)
target_compile_definitions(tilecast_security_tests PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
  TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
add_dependencies(tilecast_security_tests tilecast-coordinator tilecast-worker tilecast)
gtest_discover_tests(tilecast_security_tests
  PROPERTIES LABELS security TIMEOUT 180
  DISCOVERY_TIMEOUT 30)
