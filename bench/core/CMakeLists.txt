# Ray throughput of the renderer core alone (no service), side by side with Embree's viewer.
add_executable(tilecast_bench_core core_throughput.cpp)
target_link_libraries(tilecast_bench_core PRIVATE tilecast::core tilecast::scene
  tilecast::texture_images CLI11::CLI11
  nlohmann_json::nlohmann_json tilecast::warnings tilecast::opt)

# PLY import (tilecast's reader and assimp's, side by side) and BVH build against triangle count.
add_executable(tilecast_bench_mesh_import mesh_import.cpp)
target_link_libraries(tilecast_bench_mesh_import PRIVATE tilecast::core tilecast::scene
  assimp::assimp CLI11::CLI11 tilecast::warnings tilecast::opt)
target_include_directories(tilecast_bench_mesh_import PRIVATE ${PROJECT_SOURCE_DIR})
