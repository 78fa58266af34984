find_package(GTest REQUIRED)
include(GoogleTest)

foreach(suite core scene image service integration numerics)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/CMakeLists.txt)
    add_subdirectory(${suite})
  endif()
endforeach()
