# Coordinator: pure scheduling/job/assembly logic (no gRPC), the gRPC services and job store,
# the binary.
find_package(SQLite3 REQUIRED)
add_subdirectory(web)
add_library(tilecast_coordinator_logic STATIC
  tile_scheduler.cpp
  tile_plan.cpp
  band_assembler.cpp
  job_table.cpp
  tile_trace.cpp)
target_include_directories(tilecast_coordinator_logic PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tilecast_coordinator_logic
  PUBLIC absl::status absl::statusor absl::time tilecast::sync absl::flat_hash_map absl::inlined_vector absl::strings
         absl::str_format
         tilecast::types
  PRIVATE tilecast::warnings tilecast::opt)
add_library(tilecast::coordinator_logic ALIAS tilecast_coordinator_logic)

add_library(tilecast_coordinator_lib STATIC auth.cpp coordinator.cpp coordinator_jobs.cpp
  coordinator_services.cpp sqlite_job_store.cpp metrics.cpp)
target_link_libraries(tilecast_coordinator_lib
  PUBLIC tilecast::coordinator_logic tilecast::rpc tilecast::web absl::statusor absl::time
  PRIVATE tilecast::metrics tilecast::wire tilecast::image_io gRPC::grpc++_reflection spdlog::spdlog nlohmann_json::nlohmann_json
          SQLite::SQLite3
          tilecast::warnings tilecast::opt)
add_library(tilecast::coordinator_lib ALIAS tilecast_coordinator_lib)

add_executable(tilecast-coordinator main.cpp)
target_link_libraries(tilecast-coordinator PRIVATE tilecast::coordinator_lib tilecast::rpc
  CLI11::CLI11 spdlog::spdlog tilecast::warnings tilecast::opt)

install(TARGETS tilecast-coordinator RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
