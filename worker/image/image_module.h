// OpenImageIO lives in a module of its own, libtilecast_oiio.so, opened on first use: Debian's
// libOpenImageIO pulls in 261 shared libraries (ffmpeg, OpenCV, DCMTK, OpenVDB, ...), and loading
// them took 0.4-0.5 s and ~100 MiB of every tilecast process at start (bench/results/speed.md),
// including the many that never write an image or read a texture: `tilecast submit`, `status`,
// and workers rendering scenes without image textures. image_io.h and texture_images.h are the
// interface; this is the table the module hands their front (image_module.cpp) when opened.
#pragma once

#include <filesystem>
#include <memory>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "worker/image/image_io.h"
#include "worker/image/texture_images.h"

namespace tilecast::image_module {

// What the module implements (oiio_image_io.cpp, oiio_texture_images.cpp), with the meaning and
// errors of the functions of the same names in image_io.h and texture_images.h.
absl::StatusOr<std::unique_ptr<ImageBandWriter>> OpenBandWriter(const std::filesystem::path& path,
                                                                ImageFormat format, int width,
                                                                int height);
absl::Status WriteImage(const Image& image, const std::filesystem::path& path, ImageFormat format);
absl::StatusOr<Image> ReadImage(const std::filesystem::path& path);
void ConfigureTextureCache(int max_memory_mb);
absl::Status PrepareImageTextures(SceneDesc* desc, const TextureCacheOptions& options);

struct Api {
  // The module and its front are built from one tree; a module from another build is refused.
  static constexpr int kVersion = 1;
  int version = kVersion;
  decltype(&OpenBandWriter) open_band_writer = nullptr;
  decltype(&WriteImage) write_image = nullptr;
  decltype(&ReadImage) read_image = nullptr;
  decltype(&ConfigureTextureCache) configure_texture_cache = nullptr;
  decltype(&PrepareImageTextures) prepare_image_textures = nullptr;
};

// The module, opened once per process (any thread; later calls return the first outcome).
// INTERNAL naming the files tried and the loader's reasons when it cannot be opened.
absl::StatusOr<const Api*> Load();

// No background load: a process that exits while ld.so runs OpenImageIO's initialisers on
// another thread aborts in them (DCMTK's log4cplus asserts), and the load would not overlap
// much anyway (ld.so holds the locks that creating a thread takes).

// Whether Load() has succeeded in this process (for tests and metrics).
bool Loaded();

}  // namespace tilecast::image_module

// The module's one exported symbol.
extern "C" const tilecast::image_module::Api* tilecast_image_module_api();
