# Benchmarks: programs whose results are recorded in bench/results/, never timed tests.
foreach(suite core service accuracy)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/CMakeLists.txt)
    add_subdirectory(${suite})
  endif()
endforeach()
