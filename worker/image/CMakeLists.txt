# Image files through OpenImageIO; kept out of the renderer core.
add_library(tilecast_image_io image_io.cpp)
add_library(tilecast::image_io ALIAS tilecast_image_io)
target_link_libraries(tilecast_image_io
  PUBLIC tilecast::types absl::status absl::statusor
  PRIVATE OpenImageIO::OpenImageIO tilecast::warnings tilecast::opt)

# Image textures for the renderer core (its ImageTextureSampler), through OpenImageIO's
# TextureSystem.
add_library(tilecast_texture_images texture_images.cpp)
add_library(tilecast::texture_images ALIAS tilecast_texture_images)
target_link_libraries(tilecast_texture_images
  PUBLIC tilecast::core absl::status absl::statusor
  PRIVATE tilecast::image_io OpenImageIO::OpenImageIO absl::strings tilecast::warnings tilecast::opt)
