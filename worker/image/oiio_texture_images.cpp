// The OpenImageIO half of texture_images.h, built into the module libtilecast_oiio.so
// (image_module.h).
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/texture.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "worker/image/image_module.h"

namespace tilecast::image_module {
namespace {

namespace fs = std::filesystem;

// Big enough for any texture a render farm ships; bounds the float copy made while converting
// (12 bytes per texel: 768 MiB here), which happens before the tile cache takes over.
constexpr int64_t kMaxTexels = int64_t(8192) * 8192;

std::mutex g_system_mutex;
int g_cache_mb = 256;                     // Guarded by g_system_mutex.
OIIO::TextureSystem* g_system = nullptr;  // Guarded by g_system_mutex; never destroyed.

// The process's one TextureSystem, made when the first scene with images needs it (processes
// that never see an image texture never make it). Its own, not OpenImageIO's shared one, so
// nothing else in the process changes its cache bound.
OIIO::TextureSystem* TextureSystemForProcess() {
  std::lock_guard<std::mutex> lock(g_system_mutex);
  if (g_system == nullptr) {
    g_system = OIIO::TextureSystem::create(/*shared=*/false);
    g_system->attribute("max_memory_MB", float(g_cache_mb));
  }
  return g_system;
}

// The default folder for converted textures: this process's own, removed at a normal exit.
class ProcessTextureFolder {
 public:
  ProcessTextureFolder()
      : path_(fs::temp_directory_path() / absl::StrCat("tilecast-textures-", getpid())) {}
  ~ProcessTextureFolder() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

const fs::path& DefaultConvertedDir() {
  static const ProcessTextureFolder folder;
  return folder.path();
}

class TextureSystemSampler final : public ImageTextureSampler {
 public:
  struct Entry {
    OIIO::TextureSystem::TextureHandle* handle = nullptr;
    OIIO::TextureOpt::Wrap wrap = OIIO::TextureOpt::WrapPeriodic;
  };

  TextureSystemSampler(OIIO::TextureSystem* system, std::vector<Entry> entries)
      : system_(system), entries_(std::move(entries)) {}

  Rgb Sample(uint32_t index, double s, double t, double width_s, double width_t) const override {
    const Entry& entry = entries_[index];
    if (entry.wrap == OIIO::TextureOpt::WrapPeriodic) {
      // Wrapped in double first: far from (0, 0) a float (s, t) would lose the texel.
      s -= std::floor(s);
      t -= std::floor(t);
    }
    OIIO::TextureOpt options;
    options.swrap = options.twrap = entry.wrap;
    options.mipmode = OIIO::TextureOpt::MipModeTrilinear;
    options.interpmode = OIIO::TextureOpt::InterpBilinear;
    float rgb[3] = {0.0f, 0.0f, 0.0f};
    // The footprint is square on the surface; (s, t) may stretch it, but stays axis-aligned.
    if (!system_->texture(entry.handle, system_->get_perthread_info(), options, float(s), float(t),
                          float(width_s), 0.0f, 0.0f, float(width_t), 3, rgb)) {
      // Only an I/O failure on a texture that was read at preparation gets here; magenta shows
      // it in the image rather than a plausible colour.
      return Rgb(1.0f, 0.0f, 1.0f);
    }
    return Rgb(rgb[0], rgb[1], rgb[2]);
  }

 private:
  OIIO::TextureSystem* system_;
  std::vector<Entry> entries_;
};

absl::Status ImageError(const MaterialDesc& material, const ImageTexture& texture,
                        absl::StatusCode code, absl::string_view what) {
  return absl::Status(code, absl::StrCat("material \"", material.name, "\": image texture ",
                                         texture.name, ": ", what));
}

// Decodes `texture`, converts it to linear RGB and writes it as a mip-mapped texture in `dir`;
// returns the file's path.
absl::StatusOr<std::string> ConvertTexture(const MaterialDesc& material,
                                           const ImageTexture& texture, const fs::path& dir) {
  // Colour as stored, not premultiplied by alpha (which a base colour is not).
  OIIO::ImageSpec read_config;
  read_config.attribute("oiio:UnassociatedAlpha", 1);
  std::unique_ptr<OIIO::Filesystem::IOMemReader> memory;
  OIIO::ImageBuf source;
  if (texture.encoded) {
    memory = std::make_unique<OIIO::Filesystem::IOMemReader>(texture.encoded->data(),
                                                             texture.encoded->size());
    source.reset(absl::StrCat("embedded", texture.encoded_extension), 0, 0, nullptr, &read_config,
                 memory.get());
  } else {
    std::error_code error;
    if (!fs::is_regular_file(texture.file, error)) {
      return ImageError(material, texture, absl::StatusCode::kNotFound, "file not found");
    }
    source.reset(texture.file.string(), 0, 0, nullptr, &read_config);
  }
  if (!source.init_spec(source.name(), 0, 0)) {
    return ImageError(material, texture, absl::StatusCode::kInvalidArgument,
                      absl::StrCat("not an image OpenImageIO can read (", source.geterror(), ")"));
  }
  const OIIO::ImageSpec& spec = source.spec();
  if (spec.width < 1 || spec.height < 1 || spec.depth != 1 ||
      int64_t(spec.width) * spec.height > kMaxTexels) {
    return ImageError(
        material, texture, absl::StatusCode::kInvalidArgument,
        absl::StrCat(spec.width, "x", spec.height, "x", spec.depth,
                     " texels; a texture is a 2D image of at most ", kMaxTexels, " texels"));
  }
  if (!source.read(0, 0, /*force=*/true, OIIO::TypeDesc::FLOAT)) {
    return ImageError(material, texture, absl::StatusCode::kInvalidArgument,
                      absl::StrCat("cannot be decoded (", source.geterror(), ")"));
  }
  // RGB: grey (and grey + alpha) images repeat their one channel; alpha is not used.
  const std::vector<int> order =
      spec.nchannels >= 3 ? std::vector<int>{0, 1, 2} : std::vector<int>{0, 0, 0};
  OIIO::ImageBuf rgb = OIIO::ImageBufAlgo::channels(source, 3, order);
  if (rgb.has_error()) {
    return ImageError(material, texture, absl::StatusCode::kInvalidArgument, rgb.geterror());
  }
  std::vector<float> texels(size_t(spec.width) * spec.height * 3);
  rgb.get_pixels(OIIO::ROI::All(), OIIO::TypeDesc::FLOAT, texels.data());
  if (texture.color_space == TextureColorSpace::kSrgb) {
    for (float& value : texels) value = DecodeSrgb(value);
  }
  // Reflectances, like a material's diffuse: a float image may hold anything.
  for (size_t i = 0; i < texels.size(); ++i) {
    if (!(texels[i] >= 0.0f && texels[i] <= 1.0f)) {
      const size_t texel = i / 3;
      return ImageError(
          material, texture, absl::StatusCode::kInvalidArgument,
          absl::StrCat("texel (", texel % size_t(spec.width), ", ", texel / size_t(spec.width),
                       ") is ", texels[i], "; texels are reflectances in [0, 1]"));
    }
  }
  rgb.set_pixels(OIIO::ROI::All(), OIIO::TypeDesc::FLOAT, texels.data());

  // Named by what it holds: the same linear texels, from whatever file or job, are one file.
  const std::string digest = OIIO::ImageBufAlgo::computePixelHashSHA1(rgb);
  const fs::path converted = dir / absl::StrCat(digest, ".exr");
  std::error_code error;
  if (fs::exists(converted, error)) return converted.string();
  fs::create_directories(dir, error);
  // Written aside and renamed: another worker sharing the folder never sees half a file.
  static std::atomic<int> serial{0};
  const fs::path partial =
      dir / absl::StrCat(digest, ".partial-", getpid(), "-", serial.fetch_add(1), ".exr");
  OIIO::ImageSpec config(spec.width, spec.height, 3, OIIO::TypeDesc::HALF);
  config.tile_width = 64;
  config.tile_height = 64;
  config.tile_depth = 1;
  config.attribute("maketx:filtername", "box");
  if (!OIIO::ImageBufAlgo::make_texture(OIIO::ImageBufAlgo::MakeTxTexture, rgb, partial.string(),
                                        config)) {
    fs::remove(partial, error);
    return ImageError(material, texture, absl::StatusCode::kInternal,
                      absl::StrCat("cannot write its mip-mapped texture in \"", dir.string(),
                                   "\" (", OIIO::geterror(), ")"));
  }
  fs::rename(partial, converted, error);
  if (error) {
    fs::remove(partial, error);
    return ImageError(material, texture, absl::StatusCode::kInternal,
                      absl::StrCat("cannot store its mip-mapped texture in \"", dir.string(),
                                   "\" (", error.message(), ")"));
  }
  return converted.string();
}

}  // namespace

void ConfigureTextureCache(int max_memory_mb) {
  std::lock_guard<std::mutex> lock(g_system_mutex);
  g_cache_mb = max_memory_mb;
  if (g_system != nullptr) g_system->attribute("max_memory_MB", float(max_memory_mb));
}

absl::Status PrepareImageTextures(SceneDesc* desc, const TextureCacheOptions& options) {
  if (!desc->UsesImageTextures()) return absl::OkStatus();

  const fs::path& dir =
      options.converted_dir.empty() ? DefaultConvertedDir() : options.converted_dir;
  OIIO::TextureSystem* system = TextureSystemForProcess();
  std::vector<TextureSystemSampler::Entry> entries;
  // One conversion per source, however many materials use it.
  std::map<std::pair<std::string, const void*>, OIIO::TextureSystem::TextureHandle*> handles;
  for (MaterialDesc& material : desc->materials) {
    if (!material.diffuse_image) continue;
    ImageTexture& texture = *material.diffuse_image;
    const auto key =
        std::make_pair(texture.file.string(), static_cast<const void*>(texture.encoded.get()));
    auto found = handles.find(key);
    if (found == handles.end()) {
      absl::StatusOr<std::string> converted = ConvertTexture(material, texture, dir);
      if (!converted.ok()) return converted.status();
      OIIO::TextureSystem::TextureHandle* handle =
          system->get_texture_handle(OIIO::ustring(*converted));
      int resolution[2] = {0, 0};
      if (handle == nullptr ||
          !system->get_texture_info(handle, nullptr, 0, OIIO::ustring("resolution"),
                                    OIIO::TypeDesc(OIIO::TypeDesc::INT, 2), resolution)) {
        return ImageError(material, texture, absl::StatusCode::kInternal,
                          absl::StrCat("its converted texture \"", *converted,
                                       "\" cannot be opened (", system->geterror(), ")"));
      }
      found = handles.emplace(key, handle).first;
    }
    texture.prepared_index = uint32_t(entries.size());
    entries.push_back(
        {found->second, texture.wrap == TextureWrap::kRepeat   ? OIIO::TextureOpt::WrapPeriodic
                        : texture.wrap == TextureWrap::kMirror ? OIIO::TextureOpt::WrapMirror
                                                               : OIIO::TextureOpt::WrapClamp});
  }
  desc->texture_images = std::make_shared<TextureSystemSampler>(system, std::move(entries));
  return absl::OkStatus();
}

}  // namespace tilecast::image_module
