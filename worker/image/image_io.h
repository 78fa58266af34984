// Image files through OpenImageIO, chosen by file extension: EXR keeps linear float; PNG, TIFF
// and JPEG get 8-bit sRGB, clamped to [0, 1]. OpenImageIO is loaded on the first call
// (image_module.h); until then a process carries none of its 261 libraries. An error of that
// load (the module not installed) is the calling function's INTERNAL status.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/types/image.h"
#include "common/types/image_format.h"

namespace tilecast {

// Writes an image band by band, top to bottom, so that it is never whole in memory (the
// coordinator assembles jobs of any size this way). The file is the same as WriteImage's.
class ImageBandWriter {
 public:
  // INVALID_ARGUMENT for an empty size; INTERNAL naming the path if it cannot be created.
  static absl::StatusOr<std::unique_ptr<ImageBandWriter>> Open(const std::filesystem::path& path,
                                                               ImageFormat format, int width,
                                                               int height);
  virtual ~ImageBandWriter() = default;
  // Rows [y, y + rows) as linear float RGBA (width * rows * 4 floats); each call continues
  // where the previous one ended.
  virtual absl::Status WriteRows(int y, int rows, std::span<const float> rgba) = 0;
  // Finishes the file; INTERNAL naming the path if not every row was written or it failed.
  virtual absl::Status Close() = 0;
};

// Loads OpenImageIO now rather than at the first image (the coordinator, so that no job's
// completion waits for it). INTERNAL naming the module and why when it cannot be loaded.
absl::Status LoadImageSupport();

absl::Status WriteImage(const Image& image, const std::filesystem::path& path);
absl::Status WriteImage(const Image& image, const std::filesystem::path& path, ImageFormat format);
absl::StatusOr<Image> ReadImage(const std::filesystem::path& path);  // As linear float RGBA.

// The sRGB transfer curve, decoded: an 8-bit-style value in [0, 1] to linear. Used when reading
// sRGB images and image textures.
float DecodeSrgb(float encoded);

// A linear value's 8-bit sRGB code: round(255 * encoded), the curve computed in double precision
// (so exactly IEC 61966-2-1's code); 0 for values <= 0 and NaN, 255 for values >= 1.
uint8_t EncodeSrgb8(float linear);

}  // namespace tilecast
