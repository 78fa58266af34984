// Image textures through OpenImageIO's TextureSystem, kept out of the renderer core (which only
// sees ImageTextureSampler). Each image a scene names is decoded once, converted to linear
// RGB, and written as a tiled, mip-mapped OpenEXR texture (half floats) named by the SHA-1 of
// its linear pixels, so the same image in any scene or job is converted once per folder. The
// lookups then go through one TextureSystem per process, whose tile cache is bounded
// (ConfigureTextureCache): a scene's textures may be larger than the memory they are given.
#pragma once

#include <filesystem>

#include "absl/status/status.h"
#include "worker/core/scene_desc.h"

namespace tilecast {

struct TextureCacheOptions {
  // Where the converted textures go; created if missing. Empty: a folder of this process's own
  // under the system's temporary folder, removed when the process exits normally.
  std::filesystem::path converted_dir;
};

// Bounds the process's texture tile cache. Takes effect for lookups made after it; the
// default is 256 MiB.
void ConfigureTextureCache(int max_memory_mb);

// Converts every diffuse_image of `desc->materials` (if any) and sets desc->texture_images and
// each texture's prepared_index. Scenes without image textures are left untouched and pay
// nothing. Errors name the material and the image: NOT_FOUND for a missing file,
// INVALID_ARGUMENT for one OpenImageIO cannot read, INTERNAL when the converted texture
// cannot be written.
absl::Status PrepareImageTextures(SceneDesc* desc, const TextureCacheOptions& options = {});

}  // namespace tilecast
