# The load-test tool (ctest label `loadtest`): a tiny matrix through bench/loadtest/loadtest.py
# against real coordinator and worker processes on 127.0.0.1, then analyze.py; checks the CSV,
# the plots and the report, and that every tile size gave the same pixels.
add_test(NAME loadtest.tiny_matrix
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/loadtest_test.py
          --build ${PROJECT_BINARY_DIR} --source ${PROJECT_SOURCE_DIR})
set_tests_properties(loadtest.tiny_matrix PROPERTIES LABELS loadtest TIMEOUT 180)
