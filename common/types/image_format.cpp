#include "common/types/image_format.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"

namespace tilecast {

absl::StatusOr<ImageFormat> ImageFormatFromName(const std::string& name) {
  const std::string lower = absl::AsciiStrToLower(name);
  if (lower == "exr") return ImageFormat::kExr;
  if (lower == "png") return ImageFormat::kPng;
  if (lower == "tif" || lower == "tiff") return ImageFormat::kTiff;
  if (lower == "jpg" || lower == "jpeg") return ImageFormat::kJpeg;
  return absl::InvalidArgumentError(
      absl::StrCat("image format \"", name, "\" is not one of exr, png, tiff, jpeg"));
}

absl::StatusOr<ImageFormat> ImageFormatFromPath(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  if (extension.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "output \"", path.string(), "\": no file extension (use .exr, .png, .tif or .jpg)"));
  }
  auto format = ImageFormatFromName(extension.substr(1));
  if (!format.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("output \"", path.string(), "\": extension ", extension,
                     " is not one of .exr .png .tif .tiff .jpg .jpeg"));
  }
  return format;
}

const char* ImageFormatExtension(ImageFormat format) {
  switch (format) {
    case ImageFormat::kExr:
      return ".exr";
    case ImageFormat::kPng:
      return ".png";
    case ImageFormat::kTiff:
      return ".tif";
    case ImageFormat::kJpeg:
      return ".jpg";
  }
  return ".exr";
}

}  // namespace tilecast
