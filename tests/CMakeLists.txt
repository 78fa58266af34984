find_package(GTest REQUIRED)
include(GoogleTest)

# Tests may read the shared test meshes; CI lays shared/ beside the clone.
set(TILECAST_SHARED_SCENES "${PROJECT_SOURCE_DIR}/../shared/scenes" CACHE PATH
    "Folder with the shared test meshes (Stanford bunny, Cornell boxes, ...)")

foreach(suite core scene image service integration numerics docs)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/CMakeLists.txt)
    add_subdirectory(${suite})
  endif()
endforeach()
