# The renderer core: scene description, Embree BVH, ray casting, tile rendering.
# Deliberately free of gRPC, Protobuf, JSON and file formats, so it can be tested and
# benchmarked alone.
add_library(tilecast_core
  camera.cpp
  embree_accelerator.cpp
  filter_sampler.cpp
  texture.cpp
  ray_caster.cpp
  render_frame.cpp
  render_scene.cpp
  render_tile.cpp
)
add_library(tilecast::core ALIAS tilecast_core)
# Sources include each other by repository-relative path ("worker/core/render.h").
target_include_directories(tilecast_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_link_libraries(tilecast_core
  PUBLIC tilecast::types glm::glm absl::status absl::statusor absl::strings Threads::Threads
  PRIVATE embree tilecast::warnings tilecast::opt)
# Compiled with -O3 (cmake/tilecast_flags.cmake): every ray is cast here.
set_target_properties(tilecast_core PROPERTIES TILECAST_HOT_PATH ON)
