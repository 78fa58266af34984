# The web dashboard. web.dashboard (ctest label `web`): a real browser (Debian's chromium and
# chromium-driver, python3-selenium) against a coordinator and two workers on 127.0.0.1.
add_test(NAME web.dashboard
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/dashboard_test.py
          --build ${PROJECT_BINARY_DIR} --source ${PROJECT_SOURCE_DIR})
set_tests_properties(web.dashboard PROPERTIES LABELS web TIMEOUT 300 RUN_SERIAL TRUE)

# The dashboard's pure logic: the display picture and the session cookie (no HTTP, no browser).
add_executable(tilecast_web_tests display_image_test.cpp session_cookie_test.cpp)
target_link_libraries(tilecast_web_tests PRIVATE tilecast::web_logic GTest::gtest_main
  tilecast::warnings tilecast::opt)
gtest_discover_tests(tilecast_web_tests PROPERTIES LABELS web_logic TIMEOUT 60
  DISCOVERY_TIMEOUT 30)
