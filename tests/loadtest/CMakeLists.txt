# The load-test tool (ctest label `loadtest`): a tiny matrix through bench/loadtest/loadtest.py
# against real coordinator and worker processes on 127.0.0.1, then analyze.py; checks the CSV,
# the plots and the report, and that every tile size gave the same pixels.
add_test(NAME loadtest.tiny_matrix
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/loadtest_test.py
          --build ${PROJECT_BINARY_DIR} --source ${PROJECT_SOURCE_DIR})
# RUN_SERIAL: alone it takes about 30 s; beside the container image build it took 58 s in CI,
# close to the minute the tiny matrix is meant to take.
set_tests_properties(loadtest.tiny_matrix PROPERTIES LABELS loadtest TIMEOUT 180 RUN_SERIAL TRUE)
