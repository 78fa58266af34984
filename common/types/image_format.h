// The encodings of a finished image. EXR keeps linear float; PNG, TIFF and JPEG are 8-bit sRGB,
// clamped to [0, 1]. A value type shared by the CLI, the coordinator and image I/O.
#pragma once

#include <filesystem>
#include <string>

#include "absl/status/statusor.h"

namespace tilecast {

enum class ImageFormat { kExr, kPng, kTiff, kJpeg };

// INVALID_ARGUMENT naming the extension when it is not one of .exr .png .tif .tiff .jpg .jpeg.
absl::StatusOr<ImageFormat> ImageFormatFromPath(const std::filesystem::path& path);
absl::StatusOr<ImageFormat> ImageFormatFromName(const std::string& name);  // "exr", "png", ...
const char* ImageFormatExtension(ImageFormat format);                      // ".exr", ".png", ...

}  // namespace tilecast
