// The front of image_io.h: every call goes to the OpenImageIO module (image_module.h), opened on
// the first one.
#include "worker/image/image_io.h"

#include "worker/image/image_module.h"

namespace tilecast {

absl::Status LoadImageSupport() { return image_module::Load().status(); }

absl::Status WriteImage(const Image& image, const std::filesystem::path& path) {
  auto format = ImageFormatFromPath(path);
  if (!format.ok()) return format.status();
  return WriteImage(image, path, *format);
}

absl::StatusOr<std::unique_ptr<ImageBandWriter>> ImageBandWriter::Open(
    const std::filesystem::path& path, ImageFormat format, int width, int height) {
  absl::StatusOr<const image_module::Api*> api = image_module::Load();
  if (!api.ok()) return api.status();
  return (*api)->open_band_writer(path, format, width, height);
}

absl::Status WriteImage(const Image& image, const std::filesystem::path& path, ImageFormat format) {
  absl::StatusOr<const image_module::Api*> api = image_module::Load();
  if (!api.ok()) return api.status();
  return (*api)->write_image(image, path, format);
}

absl::StatusOr<Image> ReadImage(const std::filesystem::path& path) {
  absl::StatusOr<const image_module::Api*> api = image_module::Load();
  if (!api.ok()) return api.status();
  return (*api)->read_image(path);
}

}  // namespace tilecast
