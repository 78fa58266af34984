# Ray throughput of the renderer core alone (no service), side by side with Embree's viewer.
add_executable(tilecast_bench_core core_throughput.cpp)
target_link_libraries(tilecast_bench_core PRIVATE tilecast::core tilecast::scene CLI11::CLI11
  nlohmann_json::nlohmann_json tilecast::warnings tilecast::opt)
