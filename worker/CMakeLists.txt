# The worker service (the renderer core, scene loader and image I/O have their own
# CMakeLists in core/, scene/ and image/).
add_library(tilecast_worker_lib STATIC
  worker.cpp session.cpp render_pool.cpp scene_provider.cpp scene_cache.cpp disk_cache.cpp
  metrics.cpp)
target_include_directories(tilecast_worker_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tilecast_worker_lib
  PUBLIC absl::status absl::statusor absl::time tilecast::sync tilecast::core tilecast::proto
  PRIVATE tilecast::metrics tilecast::rpc tilecast::wire tilecast::scene tilecast::texture_images gRPC::grpc++_reflection spdlog::spdlog
          tilecast::warnings tilecast::opt)
add_library(tilecast::worker_lib ALIAS tilecast_worker_lib)

add_executable(tilecast-worker main.cpp)
target_link_libraries(tilecast-worker PRIVATE tilecast::worker_lib tilecast::rpc CLI11::CLI11
  spdlog::spdlog tilecast::warnings tilecast::opt)

install(TARGETS tilecast-worker RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
