# Image files through OpenImageIO; kept out of the renderer core.
add_library(tilecast_image_io image_io.cpp)
add_library(tilecast::image_io ALIAS tilecast_image_io)
target_link_libraries(tilecast_image_io
  PUBLIC tilecast::types absl::status absl::statusor
  PRIVATE OpenImageIO::OpenImageIO tilecast::warnings tilecast::opt)
