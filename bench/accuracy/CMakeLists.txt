# The speed/accuracy trade, measured: renders a scene across the knobs that trade one for the
# other and writes wall time and error against a converged reference as CSV
# (bench/results/accuracy*.md; plots by plot_accuracy.py).
add_executable(tilecast_bench_accuracy accuracy_sweep.cpp)
target_link_libraries(tilecast_bench_accuracy PRIVATE tilecast::core tilecast::scene tilecast::texture_images CLI11::CLI11
  tilecast::warnings tilecast::opt)

# Filter importance sampling against splatting: error at equal samples and cost per sample
# (bench/results/filter_splatting.md).
add_executable(tilecast_bench_filter_splatting filter_splatting.cpp)
target_link_libraries(tilecast_bench_filter_splatting PRIVATE tilecast::core tilecast::scene
  CLI11::CLI11 tilecast::warnings tilecast::opt)
