# The tilecast CLI: client operations (tilecast_client_lib) and the binary.
# The retry policy alone (no gRPC), so its unit tests link only it and the wire conversions.
add_library(tilecast_client_retry STATIC retry.cpp)
target_include_directories(tilecast_client_retry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tilecast_client_retry
  PUBLIC absl::status absl::time
  PRIVATE tilecast::wire tilecast::warnings tilecast::opt)
add_library(tilecast::client_retry ALIAS tilecast_client_retry)

add_library(tilecast_client_lib STATIC client.cpp cli.cpp embedded.cpp)
target_include_directories(tilecast_client_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tilecast_client_lib
  PUBLIC absl::status absl::statusor absl::time tilecast::types tilecast::client_retry
  PRIVATE tilecast::rpc tilecast::wire tilecast::scene tilecast::image_io tilecast::coordinator_lib
          tilecast::worker_lib CLI11::CLI11 spdlog::spdlog tilecast::warnings tilecast::opt)
add_library(tilecast::client_lib ALIAS tilecast_client_lib)

add_executable(tilecast main.cpp)
target_link_libraries(tilecast PRIVATE tilecast::client_lib tilecast::warnings tilecast::opt)

install(TARGETS tilecast RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
