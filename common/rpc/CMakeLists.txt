# tilecast::rpc: what every tilecast process needs at the gRPC edge besides conversions: channel
# and server settings, content digests, the log format.
find_package(OpenSSL REQUIRED)
add_library(tilecast_rpc STATIC channel.cpp digest.cpp logging.cpp port_file.cpp stop_signals.cpp)
add_library(tilecast::rpc ALIAS tilecast_rpc)
target_include_directories(tilecast_rpc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_rpc
  PUBLIC tilecast::proto absl::statusor absl::time spdlog::spdlog
  PRIVATE OpenSSL::Crypto tilecast::warnings tilecast::opt)
