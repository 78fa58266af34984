# Service overhead benchmark: `tilecast_bench_service --out bench/results/service_overhead.md`.
add_executable(tilecast_bench_service service_bench.cpp)
target_include_directories(tilecast_bench_service PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_bench_service PRIVATE
  tilecast::client_lib tilecast::coordinator_lib tilecast::worker_lib tilecast::rpc tilecast::wire
  tilecast::proto tilecast::core tilecast::scene tilecast::image_io CLI11::CLI11
  tilecast::warnings tilecast::opt)
target_compile_definitions(tilecast_bench_service PRIVATE
  TILECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TILECAST_COORDINATOR_BIN="$<TARGET_FILE:tilecast-coordinator>"
  TILECAST_WORKER_BIN="$<TARGET_FILE:tilecast-worker>")
add_dependencies(tilecast_bench_service tilecast-coordinator tilecast-worker)
