# Documentation checks: docs/operations.md against the --help of the binaries it documents,
# and the command lines of the README and docs against the flags those binaries accept.
add_executable(tilecast_docs_tests docs_test.cpp)
target_link_libraries(tilecast_docs_tests PRIVATE GTest::gtest_main tilecast::warnings)
target_compile_definitions(tilecast_docs_tests PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>"
  TILECAST_CLIENT_BIN="$<TARGET_FILE:tilecast>")
add_dependencies(tilecast_docs_tests tilecast-coordinator tilecast-worker tilecast)
gtest_discover_tests(tilecast_docs_tests
  PROPERTIES LABELS docs TIMEOUT 120
  DISCOVERY_TIMEOUT 30)
