# tilecast::types: plain values shared by the renderer core, the services and the CLI (pixel
# rectangles and images, render settings and statistics, image formats, job states, quality
# presets, the tile pixel codec, the bundle path rule). No Embree, no gRPC, no Protobuf.
add_library(tilecast_types STATIC
  bundle_path.cpp
  image.cpp
  image_format.cpp
  job_state.cpp
  pixel_filter.cpp
  quality_presets.cpp
  render_settings.cpp
  tile_codec.cpp)
add_library(tilecast::types ALIAS tilecast_types)
target_include_directories(tilecast_types PUBLIC ${PROJECT_SOURCE_DIR})
# Also linked into the OpenImageIO module (worker/image), a shared object.
set_target_properties(tilecast_types PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(tilecast_types
  PUBLIC absl::status absl::statusor absl::strings
  PRIVATE Imath::Imath tilecast::warnings tilecast::opt)
