// The OpenImageIO half of image_io.h, built into the module libtilecast_oiio.so (image_module.h).
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "absl/strings/str_cat.h"
#include "worker/image/image_module.h"

namespace tilecast::image_module {
namespace {

class OiioBandWriter final : public ImageBandWriter {
 public:
  OiioBandWriter(std::unique_ptr<OIIO::ImageOutput> out, std::filesystem::path path,
                 ImageFormat format, int width, int height)
      : out_(std::move(out)),
        path_(std::move(path)),
        format_(format),
        width_(width),
        height_(height) {}
  ~OiioBandWriter() override {
    if (out_ != nullptr) out_->close();
  }

  absl::Status WriteRows(int y, int rows, std::span<const float> rgba) override {
    if (y != next_row_ || rows < 1 || y + rows > height_ ||
        rgba.size() != size_t(width_) * size_t(rows) * 4) {
      return absl::InvalidArgumentError(absl::StrCat("writing ", path_.string(), ": rows [", y,
                                                     ", ", y + rows, ") out of order or size"));
    }
    bool ok = false;
    if (format_ == ImageFormat::kExr) {
      ok = out_->write_scanlines(y, y + rows, 0, OIIO::TypeDesc::FLOAT, rgba.data());
    } else {
      // JPEG has no alpha channel; the renderer's alpha is always 1 anyway.
      const int channels = format_ == ImageFormat::kJpeg ? 3 : 4;
      const size_t pixels = size_t(width_) * size_t(rows);
      encoded_.resize(pixels * size_t(channels));
      for (size_t i = 0; i < pixels; ++i) {
        for (int c = 0; c < channels; ++c) {
          const float value = rgba[i * 4 + size_t(c)];
          encoded_[i * size_t(channels) + size_t(c)] =
              c == 3 ? uint8_t(std::lround(std::clamp(value, 0.0f, 1.0f) * 255.0f))
                     : EncodeSrgb8(value);
        }
      }
      ok = out_->write_scanlines(y, y + rows, 0, OIIO::TypeDesc::UINT8, encoded_.data());
    }
    if (!ok) {
      return absl::InternalError(
          absl::StrCat("writing ", path_.string(), " failed: ", out_->geterror()));
    }
    next_row_ = y + rows;
    return absl::OkStatus();
  }

  absl::Status Close() override {
    const bool closed = out_->close();
    const std::string error = out_->geterror();
    out_.reset();
    if (next_row_ != height_) {
      return absl::InternalError(absl::StrCat("writing ", path_.string(), ": only ", next_row_,
                                              " of ", height_, " rows were written"));
    }
    if (!closed) {
      return absl::InternalError(absl::StrCat("writing ", path_.string(), " failed: ", error));
    }
    return absl::OkStatus();
  }

 private:
  std::unique_ptr<OIIO::ImageOutput> out_;
  const std::filesystem::path path_;
  const ImageFormat format_;
  const int width_, height_;
  int next_row_ = 0;
  std::vector<uint8_t> encoded_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<ImageBandWriter>> OpenBandWriter(const std::filesystem::path& path,
                                                                ImageFormat format, int width,
                                                                int height) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError("image: empty or inconsistent size");
  }
  // OIIO picks the writer from the file name, so a temporary name keeps the extension's format.
  std::unique_ptr<OIIO::ImageOutput> out =
      OIIO::ImageOutput::create(std::string("x") + ImageFormatExtension(format));
  if (!out) {
    return absl::InternalError(
        absl::StrCat("no OpenImageIO writer for ", path.string(), ": ", OIIO::geterror()));
  }
  bool opened = false;
  if (format == ImageFormat::kExr) {
    OIIO::ImageSpec spec(width, height, 4, OIIO::TypeDesc::FLOAT);
    spec.attribute("oiio:ColorSpace", "Linear");
    spec.attribute("compression", "zip");
    opened = out->open(path.string(), spec);
  } else {
    const int channels = format == ImageFormat::kJpeg ? 3 : 4;
    OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
    spec.attribute("oiio:ColorSpace", "sRGB");
    if (format == ImageFormat::kJpeg) spec.attribute("CompressionQuality", 95);
    // PNG rows filtered by "sub" (each byte less the one to its left; libpng's PNG_FILTER_SUB,
    // 0x10) rather than libpng's adaptive choice among all five filters per row: on rendered
    // images (the Whitted scene at 1024^2, business_card at 640x480) 24-34 % less time writing
    // the PNG and 5-6 % smaller files; the job's image_written A/B is in bench/results/speed.md.
    if (format == ImageFormat::kPng) spec.attribute("png:filter", 0x10);
    opened = out->open(path.string(), spec);
  }
  if (!opened) {
    return absl::InternalError(
        absl::StrCat("writing ", path.string(), " failed: ", out->geterror()));
  }
  return std::unique_ptr<ImageBandWriter>(
      new OiioBandWriter(std::move(out), path, format, width, height));
}

absl::Status WriteImage(const Image& image, const std::filesystem::path& path, ImageFormat format) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != size_t(image.width) * size_t(image.height) * 4) {
    return absl::InvalidArgumentError("image: empty or inconsistent size");
  }
  absl::StatusOr<std::unique_ptr<ImageBandWriter>> writer =
      OpenBandWriter(path, format, image.width, image.height);
  if (!writer.ok()) return writer.status();
  if (absl::Status rows = (*writer)->WriteRows(0, image.height, image.rgba); !rows.ok()) {
    return rows;
  }
  return (*writer)->Close();
}

absl::StatusOr<Image> ReadImage(const std::filesystem::path& path) {
  std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(path.string());
  if (!in) {
    return absl::NotFoundError(
        absl::StrCat("cannot read image ", path.string(), ": ", OIIO::geterror()));
  }
  const OIIO::ImageSpec& spec = in->spec();
  const int channels = spec.nchannels;
  std::vector<float> data(size_t(spec.width) * size_t(spec.height) * size_t(channels));
  if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, data.data())) {
    return absl::InternalError(absl::StrCat("reading ", path.string(), ": ", in->geterror()));
  }
  const bool srgb = spec.format != OIIO::TypeDesc::FLOAT && spec.format != OIIO::TypeDesc::HALF;
  Image image(spec.width, spec.height);
  // Grey files (1 channel, or grey + alpha) replicate their one colour channel.
  const int alpha_channel = channels == 2 ? 1 : (channels >= 4 ? 3 : -1);
  for (size_t i = 0; i < size_t(spec.width) * size_t(spec.height); ++i) {
    const float* pixel_in = &data[i * size_t(channels)];
    float* out = &image.rgba[i * 4];
    for (int c = 0; c < 3; ++c) {
      const float value = pixel_in[channels < 3 ? 0 : c];
      out[c] = srgb ? DecodeSrgb(value) : value;
    }
    out[3] = alpha_channel >= 0 ? pixel_in[alpha_channel] : 1.0f;
  }
  return image;
}

}  // namespace tilecast::image_module
