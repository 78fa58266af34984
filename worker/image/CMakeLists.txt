# Image files and image textures through OpenImageIO, kept out of the renderer core and out of
# every process until it writes an image or reads a texture: OpenImageIO is built into a module,
# libtilecast_oiio.so, that the fronts below open on first use (image_module.h).
add_library(tilecast_oiio MODULE oiio_image_io.cpp oiio_texture_images.cpp module_entry.cpp
  srgb.cpp)
target_link_libraries(tilecast_oiio PRIVATE tilecast::types tilecast::core
  OpenImageIO::OpenImageIO absl::status absl::statusor absl::strings tilecast::warnings
  tilecast::opt)
# Only tilecast_image_module_api is exported; a symbol the module lacks is a link error here
# rather than a dlopen failure later (not under the sanitizers, whose runtimes the executable
# brings).
set_target_properties(tilecast_oiio PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
if(NOT TILECAST_ASAN AND NOT TILECAST_TSAN)
  target_link_options(tilecast_oiio PRIVATE -Wl,--no-undefined)
endif()
# <prefix>/lib/tilecast, where image_module.cpp looks first (<prefix>/bin/../lib/tilecast).
install(TARGETS tilecast_oiio LIBRARY DESTINATION lib/tilecast)

add_library(tilecast_image_io image_io.cpp image_module.cpp srgb.cpp)
add_library(tilecast::image_io ALIAS tilecast_image_io)
target_link_libraries(tilecast_image_io
  PUBLIC tilecast::types absl::status absl::statusor
  PRIVATE tilecast::core absl::strings ${CMAKE_DL_LIBS} tilecast::warnings tilecast::opt)
# The build tree's module, for binaries run from the build tree.
target_compile_definitions(tilecast_image_io
  PRIVATE TILECAST_IMAGE_MODULE_BUILD_PATH="$<TARGET_FILE:tilecast_oiio>")
add_dependencies(tilecast_image_io tilecast_oiio)

# Image textures for the renderer core (its ImageTextureSampler).
add_library(tilecast_texture_images texture_images.cpp)
add_library(tilecast::texture_images ALIAS tilecast_texture_images)
target_link_libraries(tilecast_texture_images
  PUBLIC tilecast::core absl::status absl::statusor
  PRIVATE tilecast::image_io tilecast::warnings tilecast::opt)
