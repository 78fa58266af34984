# tilecast_proto: the tilecast.v1 messages and gRPC stubs, plus a client stub for
# grpc.health.v1 (servers implement it with grpc::EnableDefaultHealthCheckService).
find_package(Protobuf REQUIRED GLOBAL)
find_package(gRPC CONFIG REQUIRED GLOBAL)

set(tilecast_protos
  tilecast/v1/types.proto
  tilecast/v1/render_service.proto
  tilecast/v1/worker_service.proto
  tilecast/v1/errors.proto
  tilecast/store/v1/stored_job.proto
  grpc/health/v1/health.proto)

add_library(tilecast_proto STATIC)
target_sources(tilecast_proto PRIVATE ${tilecast_protos})
protobuf_generate(TARGET tilecast_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET tilecast_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(tilecast_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(tilecast_proto PUBLIC protobuf::libprotobuf gRPC::grpc++
  PRIVATE tilecast::opt)
# Generated code is not ours to warn about.
set_target_properties(tilecast_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(tilecast::proto ALIAS tilecast_proto)
