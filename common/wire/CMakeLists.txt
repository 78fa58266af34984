# tilecast::wire: every conversion between the tilecast.v1 protos and tilecast::types, and the
# absl::Status <-> grpc::Status mapping, each written once.
add_library(tilecast_wire STATIC wire.cpp)
add_library(tilecast::wire ALIAS tilecast_wire)
target_include_directories(tilecast_wire PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_wire
  PUBLIC tilecast::proto tilecast::types absl::status absl::statusor absl::time
  PRIVATE tilecast::warnings tilecast::opt)
