// The front of texture_images.h: scenes without image textures never open the OpenImageIO
// module (image_module.h); the cache size is kept until it is opened.
#include "worker/image/texture_images.h"

#include <mutex>
#include <optional>

#include "worker/image/image_module.h"

namespace tilecast {
namespace {

std::mutex g_cache_mutex;
std::optional<int> g_cache_mb;  // Guarded by g_cache_mutex: the latest ConfigureTextureCache.

}  // namespace

void ConfigureTextureCache(int max_memory_mb) {
  std::lock_guard<std::mutex> lock(g_cache_mutex);
  g_cache_mb = max_memory_mb;
  if (!image_module::Loaded()) return;  // Applied when a scene with textures opens it.
  absl::StatusOr<const image_module::Api*> api = image_module::Load();
  if (api.ok()) (*api)->configure_texture_cache(max_memory_mb);
}

absl::Status PrepareImageTextures(SceneDesc* desc, const TextureCacheOptions& options) {
  if (!desc->UsesImageTextures()) return absl::OkStatus();
  absl::StatusOr<const image_module::Api*> api = image_module::Load();
  if (!api.ok()) return api.status();
  {
    std::lock_guard<std::mutex> lock(g_cache_mutex);
    if (g_cache_mb) (*api)->configure_texture_cache(*g_cache_mb);
  }
  return (*api)->prepare_image_textures(desc, options);
}

}  // namespace tilecast
