// Image files through OpenImageIO, chosen by file extension: EXR keeps linear float; PNG, TIFF
// and JPEG get 8-bit sRGB, clamped to [0, 1].
#pragma once

#include <filesystem>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/types/image.h"
#include "common/types/image_format.h"

namespace tilecast {

absl::Status WriteImage(const Image& image, const std::filesystem::path& path);
absl::Status WriteImage(const Image& image, const std::filesystem::path& path, ImageFormat format);
absl::StatusOr<Image> ReadImage(const std::filesystem::path& path);  // As linear float RGBA.

}  // namespace tilecast
