# tilecast::metrics: the Prometheus edge shared by the coordinator and the worker: histogram
# counts the services keep under their own locks (histogram.h, no prometheus-cpp), metric
# families built from a snapshot at scrape time, and the /metrics HTTP endpoint (prometheus-cpp's
# text format; why not its Exposer: metrics.h).
find_package(prometheus-cpp CONFIG REQUIRED)
add_library(tilecast_metrics STATIC metrics.cpp)
add_library(tilecast::metrics ALIAS tilecast_metrics)
target_include_directories(tilecast_metrics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_metrics
  PUBLIC prometheus-cpp::core absl::statusor Threads::Threads
  PRIVATE spdlog::spdlog absl::strings absl::time tilecast::warnings tilecast::opt)
