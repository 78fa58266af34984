#include "common/wire/wire.h"

#include <tuple>

#include "absl/strings/cord.h"
#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/types/optional.h"
#include "google/protobuf/stubs/common.h"
#include "tilecast/v1/errors.pb.h"

namespace tilecast::wire {
namespace {

// The absl::Status payload key, and the Any type URL, of an ErrorInfo.
constexpr char kErrorInfoType[] = "type.googleapis.com/google.rpc.ErrorInfo";
constexpr char kErrorDomain[] = "tilecast";

}  // namespace

absl::Status WithReason(absl::Status status, std::string_view reason) {
  if (status.ok()) return status;
  v1::ErrorInfo info;
  info.set_reason(std::string(reason));
  info.set_domain(kErrorDomain);
  status.SetPayload(kErrorInfoType, absl::Cord(info.SerializeAsString()));
  return status;
}

std::string ErrorReason(const absl::Status& status) {
  absl::optional<absl::Cord> payload = status.GetPayload(kErrorInfoType);
  if (!payload.has_value()) return "";
  v1::ErrorInfo info;
  if (!info.ParseFromString(std::string(*payload)) || info.domain() != kErrorDomain) return "";
  return info.reason();
}

std::string ProtoSafeText(absl::string_view text) {
  if (google::protobuf::internal::IsStructurallyValidUTF8(text.data(), int(text.size()))) {
    return std::string(text);
  }
  return absl::CHexEscape(text);
}

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  const auto code = static_cast<grpc::StatusCode>(status.code());
  std::string message(status.message());
  absl::optional<absl::Cord> payload = status.GetPayload(kErrorInfoType);
  if (!payload.has_value()) return grpc::Status(code, message);
  v1::RpcStatus details;
  details.set_code(int(status.code()));
  // RpcStatus.message is a proto3 string: details holding invalid UTF-8 would not parse and the
  // reason would be lost with them (found by tests/fuzz/wire). The grpc::Status message above
  // still carries the text unchanged.
  details.set_message(ProtoSafeText(message));
  google::protobuf::Any* any = details.add_details();
  any->set_type_url(kErrorInfoType);
  any->set_value(std::string(*payload));
  return grpc::Status(code, message, details.SerializeAsString());
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  absl::Status out(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
  v1::RpcStatus details;
  if (!status.error_details().empty() && details.ParseFromString(status.error_details())) {
    for (const google::protobuf::Any& any : details.details()) {
      if (any.type_url() == kErrorInfoType) out.SetPayload(kErrorInfoType, absl::Cord(any.value()));
    }
  }
  return out;
}

TileRect FromProto(const v1::PixelRect& r) { return TileRect{r.x0(), r.y0(), r.x1(), r.y1()}; }

v1::PixelRect ToProto(const TileRect& rect) {
  v1::PixelRect r;
  r.set_x0(rect.x0);
  r.set_y0(rect.y0);
  r.set_x1(rect.x1);
  r.set_y1(rect.y1);
  return r;
}

RenderStats FromProto(const v1::RayStats& s) {
  RenderStats r;
  r.primary_rays = s.primary_rays();
  r.shadow_rays = s.shadow_rays();
  r.secondary_rays = s.secondary_rays();
  r.clamped_samples = s.clamped_samples();
  return r;
}

v1::RayStats ToProto(const RenderStats& stats) {
  v1::RayStats out;
  out.set_primary_rays(stats.primary_rays);
  out.set_shadow_rays(stats.shadow_rays);
  out.set_secondary_rays(stats.secondary_rays);
  out.set_clamped_samples(stats.clamped_samples);
  return out;
}

v1::PixelFilterType ToProto(PixelFilterType type) {
  switch (type) {
    case PixelFilterType::kBox:
      return v1::PIXEL_FILTER_TYPE_BOX;
    case PixelFilterType::kTent:
      return v1::PIXEL_FILTER_TYPE_TENT;
    case PixelFilterType::kGaussian:
      return v1::PIXEL_FILTER_TYPE_GAUSSIAN;
    case PixelFilterType::kMitchell:
      return v1::PIXEL_FILTER_TYPE_MITCHELL;
    case PixelFilterType::kLanczos:
      return v1::PIXEL_FILTER_TYPE_LANCZOS;
  }
  return v1::PIXEL_FILTER_TYPE_UNSPECIFIED;
}

v1::PixelFilter ToProto(const PixelFilter& filter) {
  v1::PixelFilter out;
  out.set_type(ToProto(filter.type));
  out.set_radius(filter.radius);
  // Only the type's own parameters: FromProto rejects the others, as scene files do.
  if (filter.type == PixelFilterType::kGaussian) out.set_sigma(filter.sigma);
  if (filter.type == PixelFilterType::kMitchell) {
    out.set_b(filter.b);
    out.set_c(filter.c);
  }
  return out;
}

absl::StatusOr<PixelFilter> FromProto(const v1::PixelFilter& filter, std::string_view field) {
  const std::string path(field);
  PixelFilter out;
  switch (filter.type()) {
    case v1::PIXEL_FILTER_TYPE_BOX:
      out.type = PixelFilterType::kBox;
      break;
    case v1::PIXEL_FILTER_TYPE_TENT:
      out.type = PixelFilterType::kTent;
      break;
    case v1::PIXEL_FILTER_TYPE_GAUSSIAN:
      out.type = PixelFilterType::kGaussian;
      break;
    case v1::PIXEL_FILTER_TYPE_MITCHELL:
      out.type = PixelFilterType::kMitchell;
      break;
    case v1::PIXEL_FILTER_TYPE_LANCZOS:
      out.type = PixelFilterType::kLanczos;
      break;
    case v1::PIXEL_FILTER_TYPE_UNSPECIFIED:
      return absl::InvalidArgumentError(
          absl::StrCat(path, ".type: required when ", path,
                       " is set (BOX, TENT, GAUSSIAN, MITCHELL or LANCZOS)"));
    default:
      return absl::InvalidArgumentError(
          absl::StrCat(path, ".type: ", int(filter.type()),
                       " is not a PixelFilterType (1: BOX ... 5: LANCZOS)"));
  }
  out.radius = filter.radius();
  const bool gaussian = out.type == PixelFilterType::kGaussian;
  const bool mitchell = out.type == PixelFilterType::kMitchell;
  for (const auto& [name, present, allowed, type_name] :
       {std::tuple{"sigma", filter.has_sigma(), gaussian, "GAUSSIAN"},
        {"b", filter.has_b(), mitchell, "MITCHELL"},
        {"c", filter.has_c(), mitchell, "MITCHELL"}}) {
    if (present && !allowed) {
      return absl::InvalidArgumentError(absl::StrCat(path, ".", name, ": only for type ", type_name,
                                                     ", not ",
                                                     v1::PixelFilterType_Name(filter.type())));
    }
  }
  if (filter.has_sigma()) out.sigma = filter.sigma();
  if (filter.has_b()) out.b = filter.b();
  if (filter.has_c()) out.c = filter.c();
  return out;
}

v1::RenderSettings ToProto(const RenderSettings& settings) {
  v1::RenderSettings out;
  out.set_width(settings.width);
  out.set_height(settings.height);
  out.set_spp(settings.spp);
  out.set_max_depth(settings.max_depth);
  out.set_light_samples(settings.light_samples);
  out.set_seed(settings.seed);
  // Left out when off, so such a job's settings are what they were before the knob existed.
  if (settings.min_ray_weight != 0.0f) out.set_min_ray_weight(settings.min_ray_weight);
  *out.mutable_filter() = ToProto(settings.filter);
  return out;
}

RenderSettings FromProto(const v1::RenderSettings& s) {
  RenderSettings out;
  out.width = s.width();
  out.height = s.height();
  out.spp = s.spp();
  out.max_depth = s.max_depth();
  out.light_samples = s.light_samples();
  out.seed = s.seed();
  out.min_ray_weight = s.min_ray_weight();  // 0 when absent.
  if (s.has_filter()) {
    // The coordinator checks the filter with the StatusOr FromProto before it stores a job, so a
    // bad one only reaches here from a request that was never validated; it stays the box.
    absl::StatusOr<PixelFilter> filter = FromProto(s.filter());
    if (filter.ok()) out.filter = *filter;
  }
  return out;
}

v1::TilePrecision ToProto(TilePrecision precision) {
  switch (precision) {
    case TilePrecision::kFloat32:
      return v1::TILE_PRECISION_FLOAT32;
    case TilePrecision::kFloat16:
      return v1::TILE_PRECISION_FLOAT16;
  }
  return v1::TILE_PRECISION_FLOAT32;
}

absl::StatusOr<TilePrecision> FromProto(v1::TilePrecision precision, std::string_view field) {
  switch (precision) {
    case v1::TILE_PRECISION_UNSPECIFIED:
    case v1::TILE_PRECISION_FLOAT32:
      return TilePrecision::kFloat32;
    case v1::TILE_PRECISION_FLOAT16:
      return TilePrecision::kFloat16;
    default:
      return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": ", int(precision),
                                                     " is not a TilePrecision (0 or 1: FLOAT32, "
                                                     "2: FLOAT16)"));
  }
}

v1::ImageFormat ToProto(ImageFormat format) {
  switch (format) {
    case ImageFormat::kExr:
      return v1::IMAGE_FORMAT_EXR;
    case ImageFormat::kPng:
      return v1::IMAGE_FORMAT_PNG;
    case ImageFormat::kTiff:
      return v1::IMAGE_FORMAT_TIFF;
    case ImageFormat::kJpeg:
      return v1::IMAGE_FORMAT_JPEG;
  }
  return v1::IMAGE_FORMAT_UNSPECIFIED;
}

absl::StatusOr<ImageFormat> FromProto(v1::ImageFormat format, std::string_view field) {
  switch (format) {
    case v1::IMAGE_FORMAT_EXR:
      return ImageFormat::kExr;
    case v1::IMAGE_FORMAT_PNG:
      return ImageFormat::kPng;
    case v1::IMAGE_FORMAT_TIFF:
      return ImageFormat::kTiff;
    case v1::IMAGE_FORMAT_JPEG:
      return ImageFormat::kJpeg;
    case v1::IMAGE_FORMAT_UNSPECIFIED:
      return absl::InvalidArgumentError(
          absl::StrCat(std::string(field), ": required (EXR, PNG, TIFF or JPEG)"));
    default:
      return absl::InvalidArgumentError(
          absl::StrCat(std::string(field), ": ", int(format),
                       " is not an ImageFormat (EXR, PNG, TIFF or JPEG)"));
  }
}

v1::JobState ToProto(JobState state) {
  switch (state) {
    case JobState::kQueued:
      return v1::JOB_STATE_QUEUED;
    case JobState::kRunning:
      return v1::JOB_STATE_RUNNING;
    case JobState::kCompleted:
      return v1::JOB_STATE_COMPLETED;
    case JobState::kFailed:
      return v1::JOB_STATE_FAILED;
    case JobState::kCancelled:
      return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

absl::StatusOr<JobState> FromProto(v1::JobState state, std::string_view field) {
  switch (state) {
    case v1::JOB_STATE_QUEUED:
      return JobState::kQueued;
    case v1::JOB_STATE_RUNNING:
      return JobState::kRunning;
    case v1::JOB_STATE_COMPLETED:
      return JobState::kCompleted;
    case v1::JOB_STATE_FAILED:
      return JobState::kFailed;
    case v1::JOB_STATE_CANCELLED:
      return JobState::kCancelled;
    default:
      return absl::InvalidArgumentError(
          absl::StrCat(std::string(field), ": ", int(state), " is not a JobState"));
  }
}

google::protobuf::Timestamp ToProto(absl::Time time) {
  google::protobuf::Timestamp out;
  const int64_t nanos = absl::ToUnixNanos(time);
  out.set_seconds(nanos / 1'000'000'000);
  out.set_nanos(int32_t(nanos % 1'000'000'000));
  return out;
}

absl::Time FromProto(const google::protobuf::Timestamp& time) {
  return absl::FromUnixSeconds(time.seconds()) + absl::Nanoseconds(time.nanos());
}

google::protobuf::Duration ToProto(absl::Duration duration) {
  google::protobuf::Duration out;
  const int64_t nanos = absl::ToInt64Nanoseconds(duration);
  out.set_seconds(nanos / 1'000'000'000);
  out.set_nanos(int32_t(nanos % 1'000'000'000));
  return out;
}

absl::Duration FromProto(const google::protobuf::Duration& duration) {
  return absl::Seconds(duration.seconds()) + absl::Nanoseconds(duration.nanos());
}

}  // namespace tilecast::wire
