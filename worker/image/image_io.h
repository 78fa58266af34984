// Image files through OpenImageIO, chosen by file extension: EXR keeps linear float; PNG, TIFF
// and JPEG get 8-bit sRGB, clamped to [0, 1].
#pragma once

#include <filesystem>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "worker/core/image.h"

namespace tilecast {

enum class ImageFormat { kExr, kPng, kTiff, kJpeg };

// INVALID_ARGUMENT naming the extension when it is not one of .exr .png .tif .tiff .jpg .jpeg.
absl::StatusOr<ImageFormat> ImageFormatFromPath(const std::filesystem::path& path);
absl::StatusOr<ImageFormat> ImageFormatFromName(const std::string& name);  // "exr", "png", ...
const char* ImageFormatExtension(ImageFormat format);                      // ".exr", ".png", ...

absl::Status WriteImage(const Image& image, const std::filesystem::path& path);
absl::Status WriteImage(const Image& image, const std::filesystem::path& path, ImageFormat format);
absl::StatusOr<Image> ReadImage(const std::filesystem::path& path);  // As linear float RGBA.

}  // namespace tilecast
