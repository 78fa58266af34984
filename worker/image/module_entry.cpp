// The module's entry point: the table of its functions (image_module.h).
#include "worker/image/image_module.h"

extern "C" __attribute__((visibility("default"))) const tilecast::image_module::Api*
tilecast_image_module_api() {
  using namespace tilecast::image_module;
  static const Api api = [] {
    Api table;
    table.open_band_writer = &OpenBandWriter;
    table.write_image = &WriteImage;
    table.read_image = &ReadImage;
    table.configure_texture_cache = &ConfigureTextureCache;
    table.prepare_image_textures = &PrepareImageTextures;
    return table;
  }();
  return &api;
}
