// The wire library: every conversion keeps every field, unknown enum values are errors that
// name the field, and error reasons survive the trip through a grpc::Status.
#include "common/wire/wire.h"

#include <gtest/gtest.h>

#include <vector>

#include "tilecast/v1/errors.pb.h"
#include "tilecast/v1/worker_service.pb.h"

namespace tilecast::wire {
namespace {

TEST(Wire, RenderSettingsKeepEveryField) {
  RenderSettings settings;
  settings.width = 321;
  settings.height = 123;
  settings.spp = 17;
  settings.max_depth = 0;  // Explicit presence: 0 must still be sent.
  settings.light_samples = 9;
  settings.seed = 0xdeadbeefu;
  settings.min_ray_weight = 1.0f / 255;
  const v1::RenderSettings proto = ToProto(settings);
  EXPECT_TRUE(proto.has_max_depth());
  EXPECT_EQ(proto.width(), 321);
  EXPECT_EQ(proto.height(), 123);
  EXPECT_EQ(proto.spp(), 17);
  EXPECT_EQ(proto.light_samples(), 9);
  EXPECT_EQ(proto.seed(), 0xdeadbeefu);
  const RenderSettings back = FromProto(proto);
  EXPECT_EQ(back.width, 321);
  EXPECT_EQ(back.height, 123);
  EXPECT_EQ(back.spp, 17);
  EXPECT_EQ(back.max_depth, 0);
  EXPECT_EQ(back.light_samples, 9);
  EXPECT_EQ(back.seed, 0xdeadbeefu);
  EXPECT_EQ(back.min_ray_weight, 1.0f / 255);
}

// Off (0) is left out of the message, so a job without the cut-off sends what it sent before
// the field existed; absent reads back as off.
TEST(Wire, MinRayWeightOffIsAbsent) {
  RenderSettings settings;
  const v1::RenderSettings proto = ToProto(settings);
  EXPECT_FALSE(proto.has_min_ray_weight());
  EXPECT_EQ(FromProto(proto).min_ray_weight, 0.0f);
  settings.min_ray_weight = 0.5f;
  EXPECT_TRUE(ToProto(settings).has_min_ray_weight());
}

// Every type with non-default values of its own parameters survives ToProto and FromProto,
// through RenderSettings too; the other types' parameters are not sent.
TEST(Wire, PixelFilterKeepsEveryTypeAndParameter) {
  std::vector<PixelFilter> filters;
  for (PixelFilterType type :
       {PixelFilterType::kBox, PixelFilterType::kTent, PixelFilterType::kGaussian,
        PixelFilterType::kMitchell, PixelFilterType::kLanczos}) {
    PixelFilter filter;
    filter.type = type;
    filters.push_back(filter);  // Default radius (0) and parameters.
    filter.radius = 1.25;
    if (type == PixelFilterType::kGaussian) filter.sigma = 0.375;
    if (type == PixelFilterType::kMitchell) {
      filter.b = 0.0;  // Explicit presence: 0 is not "absent".
      filter.c = 0.75;
    }
    filters.push_back(filter);
  }
  for (const PixelFilter& filter : filters) {
    const std::string name(PixelFilterName(filter.type));
    const v1::PixelFilter proto = ToProto(filter);
    EXPECT_EQ(proto.radius(), filter.radius) << name;
    EXPECT_EQ(proto.has_sigma(), filter.type == PixelFilterType::kGaussian) << name;
    EXPECT_EQ(proto.has_b(), filter.type == PixelFilterType::kMitchell) << name;
    EXPECT_EQ(proto.has_c(), filter.type == PixelFilterType::kMitchell) << name;
    absl::StatusOr<PixelFilter> back = FromProto(proto);
    ASSERT_TRUE(back.ok()) << name << ": " << back.status();
    EXPECT_EQ(*back, filter) << name;
    RenderSettings settings;
    settings.filter = filter;
    const v1::RenderSettings wire = ToProto(settings);
    EXPECT_TRUE(wire.has_filter());
    EXPECT_EQ(FromProto(wire).filter, filter) << name;
  }
  EXPECT_EQ(ToProto(PixelFilter{}).type(), v1::PIXEL_FILTER_TYPE_BOX);
  // Absent parameters are the defaults: 0.5, 1/3, 1/3.
  v1::PixelFilter bare;
  bare.set_type(v1::PIXEL_FILTER_TYPE_MITCHELL);
  absl::StatusOr<PixelFilter> mitchell = FromProto(bare);
  ASSERT_TRUE(mitchell.ok()) << mitchell.status();
  EXPECT_EQ(mitchell->b, 1.0 / 3.0);
  EXPECT_EQ(mitchell->c, 1.0 / 3.0);
  bare.set_type(v1::PIXEL_FILTER_TYPE_GAUSSIAN);
  absl::StatusOr<PixelFilter> gaussian = FromProto(bare);
  ASSERT_TRUE(gaussian.ok()) << gaussian.status();
  EXPECT_EQ(gaussian->sigma, 0.5);
}

// An absent filter is the box; a present one must say which type, and carry only its own
// parameters, each error naming the field under the caller's prefix.
TEST(Wire, PixelFilterErrorsNameTheField) {
  EXPECT_EQ(FromProto(v1::RenderSettings{}).filter, PixelFilter{});
  v1::PixelFilter filter;  // UNSPECIFIED.
  EXPECT_EQ(FromProto(filter).status(),
            absl::InvalidArgumentError("settings.filter.type: required when settings.filter is "
                                       "set (BOX, TENT, GAUSSIAN, MITCHELL or LANCZOS)"));
  filter.set_type(static_cast<v1::PixelFilterType>(42));  // Proto3 enums are open.
  EXPECT_EQ(FromProto(filter, "job.filter").status(),
            absl::InvalidArgumentError(
                "job.filter.type: 42 is not a PixelFilterType (1: BOX ... 5: LANCZOS)"));
  filter.set_type(v1::PIXEL_FILTER_TYPE_BOX);
  filter.set_sigma(1.0);
  EXPECT_EQ(FromProto(filter).status(),
            absl::InvalidArgumentError(
                "settings.filter.sigma: only for type GAUSSIAN, not PIXEL_FILTER_TYPE_BOX"));
  filter.clear_sigma();
  filter.set_type(v1::PIXEL_FILTER_TYPE_GAUSSIAN);
  filter.set_c(0.2);
  EXPECT_EQ(FromProto(filter).status(),
            absl::InvalidArgumentError(
                "settings.filter.c: only for type MITCHELL, not PIXEL_FILTER_TYPE_GAUSSIAN"));
  // The plain RenderSettings conversion (worker side, after the coordinator checked) reads a
  // bad filter as the box rather than failing.
  v1::RenderSettings settings;
  *settings.mutable_filter() = filter;
  EXPECT_EQ(FromProto(settings).filter, PixelFilter{});
}

TEST(Wire, RayStatsKeepEveryCounter) {
  RenderStats stats;
  stats.primary_rays = 1;
  stats.shadow_rays = 22;
  stats.secondary_rays = 333;
  stats.clamped_samples = 4444;
  const v1::RayStats proto = ToProto(stats);
  EXPECT_EQ(proto.primary_rays(), 1u);
  EXPECT_EQ(proto.shadow_rays(), 22u);
  EXPECT_EQ(proto.secondary_rays(), 333u);
  EXPECT_EQ(proto.clamped_samples(), 4444u);
  const RenderStats back = FromProto(proto);
  EXPECT_EQ(back.primary_rays, 1u);
  EXPECT_EQ(back.shadow_rays, 22u);
  EXPECT_EQ(back.secondary_rays, 333u);
  EXPECT_EQ(back.clamped_samples, 4444u);
}

TEST(Wire, RectsKeepTheirCorners) {
  const TileRect rect{1, 2, 30, 40};
  const v1::PixelRect proto = ToProto(rect);
  EXPECT_EQ(proto.x0(), 1);
  EXPECT_EQ(proto.y0(), 2);
  EXPECT_EQ(proto.x1(), 30);
  EXPECT_EQ(proto.y1(), 40);
  EXPECT_EQ(FromProto(proto), rect);
}

TEST(Wire, EveryEnumValueRoundTripsAndUnknownValuesNameTheField) {
  for (ImageFormat f :
       {ImageFormat::kExr, ImageFormat::kPng, ImageFormat::kTiff, ImageFormat::kJpeg}) {
    absl::StatusOr<ImageFormat> back = FromProto(ToProto(f));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, f);
  }
  EXPECT_EQ(ToProto(ImageFormat::kPng), v1::IMAGE_FORMAT_PNG);
  EXPECT_EQ(ToProto(ImageFormat::kJpeg), v1::IMAGE_FORMAT_JPEG);
  absl::StatusOr<ImageFormat> unspecified = FromProto(v1::IMAGE_FORMAT_UNSPECIFIED);
  EXPECT_EQ(unspecified.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(unspecified.status().message(), "format: required (EXR, PNG, TIFF or JPEG)");
  absl::StatusOr<ImageFormat> newer = FromProto(static_cast<v1::ImageFormat>(9), "status.format");
  EXPECT_EQ(newer.status().message(),
            "status.format: 9 is not an ImageFormat (EXR, PNG, TIFF or JPEG)");

  for (JobState s : {JobState::kQueued, JobState::kRunning, JobState::kCompleted, JobState::kFailed,
                     JobState::kCancelled}) {
    absl::StatusOr<JobState> back = FromProto(ToProto(s));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, s);
  }
  EXPECT_EQ(ToProto(JobState::kFailed), v1::JOB_STATE_FAILED);
  EXPECT_EQ(ToProto(JobState::kCancelled), v1::JOB_STATE_CANCELLED);
  absl::StatusOr<JobState> unknown = FromProto(static_cast<v1::JobState>(42), "job.state");
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(unknown.status().message(), "job.state: 42 is not a JobState");

  for (TilePrecision p : {TilePrecision::kFloat32, TilePrecision::kFloat16}) {
    absl::StatusOr<TilePrecision> back = FromProto(ToProto(p));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, p);
  }
  EXPECT_EQ(ToProto(TilePrecision::kFloat16), v1::TILE_PRECISION_FLOAT16);
  absl::StatusOr<TilePrecision> defaulted = FromProto(v1::TILE_PRECISION_UNSPECIFIED);
  ASSERT_TRUE(defaulted.ok());
  EXPECT_EQ(*defaulted, TilePrecision::kFloat32);
  absl::StatusOr<TilePrecision> bad = FromProto(static_cast<v1::TilePrecision>(7), "spec.tp");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.status().message().substr(0, 11), "spec.tp: 7 ");
}

TEST(Wire, TimesAndDurationsKeepNanoseconds) {
  const absl::Time t = absl::FromUnixNanos(1'700'000'000'123'456'789);
  const google::protobuf::Timestamp ts = ToProto(t);
  EXPECT_EQ(ts.seconds(), 1'700'000'000);
  EXPECT_EQ(ts.nanos(), 123'456'789);
  EXPECT_EQ(FromProto(ts), t);
  const absl::Duration d = absl::Seconds(6) + absl::Nanoseconds(5);
  const google::protobuf::Duration dp = ToProto(d);
  EXPECT_EQ(dp.seconds(), 6);
  EXPECT_EQ(dp.nanos(), 5);
  EXPECT_EQ(FromProto(dp), d);
}

TEST(Wire, StatusCodeAndMessageCrossTheEdgeUnchanged) {
  const absl::Status inside = absl::ResourceExhaustedError("tile_size: too big");
  const grpc::Status edge = ToGrpcStatus(inside);
  EXPECT_EQ(edge.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(edge.error_message(), "tile_size: too big");
  EXPECT_TRUE(edge.error_details().empty());  // No reason, no details.
  const absl::Status back = FromGrpcStatus(edge);
  EXPECT_EQ(back, inside);
  EXPECT_EQ(ErrorReason(back), "");
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
}

TEST(Wire, ReasonTravelsAsStandardErrorInfoDetails) {
  const absl::Status inside =
      WithReason(absl::UnavailableError("coordinator is shutting down"), kReasonDraining);
  EXPECT_EQ(ErrorReason(inside), "DRAINING");
  const grpc::Status edge = ToGrpcStatus(inside);
  EXPECT_EQ(edge.error_code(), grpc::StatusCode::UNAVAILABLE);
  // The details decode as a google.rpc.Status-shaped message holding a google.rpc.ErrorInfo.
  v1::RpcStatus details;
  ASSERT_TRUE(details.ParseFromString(edge.error_details()));
  EXPECT_EQ(details.code(), int(grpc::StatusCode::UNAVAILABLE));
  EXPECT_EQ(details.message(), "coordinator is shutting down");
  ASSERT_EQ(details.details_size(), 1);
  EXPECT_EQ(details.details(0).type_url(), "type.googleapis.com/google.rpc.ErrorInfo");
  v1::ErrorInfo info;
  ASSERT_TRUE(info.ParseFromString(details.details(0).value()));
  EXPECT_EQ(info.reason(), "DRAINING");
  EXPECT_EQ(info.domain(), "tilecast");
  // And back: the client decides on the reason, not on the text.
  const absl::Status back = FromGrpcStatus(edge);
  EXPECT_EQ(back.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(ErrorReason(back), "DRAINING");
  EXPECT_EQ(ErrorReason(FromGrpcStatus(
                grpc::Status(grpc::StatusCode::UNAVAILABLE, "the word draining in the text"))),
            "");
}

TEST(Wire, TextThatIsNotUtf8IsEscapedSoTheMessageStillParses) {
  EXPECT_EQ(ProtoSafeText("scene.json: ok"), "scene.json: ok");
  EXPECT_EQ(ProtoSafeText("caf\xc3\xa9.obj"), "caf\xc3\xa9.obj");  // UTF-8 stays readable.
  EXPECT_EQ(ProtoSafeText("bad byte \xff here"), "bad byte \\xff here");
  // A worker's failure report quoting raw file bytes still reaches the coordinator whole.
  v1::AttachRequest report;
  report.mutable_job_failure()->set_job_id("job-1");
  report.mutable_job_failure()->set_message(ProtoSafeText("mesh.ply: unexpected \x80\xfe"));
  v1::AttachRequest parsed;
  ASSERT_TRUE(parsed.ParseFromString(report.SerializeAsString()));
  EXPECT_EQ(parsed.job_failure().message(), "mesh.ply: unexpected \\x80\\xfe");
  // The same text in a reason-carrying status keeps its details parseable.
  const grpc::Status edge =
      ToGrpcStatus(WithReason(absl::UnavailableError("\xff draining"), kReasonDraining));
  EXPECT_EQ(ErrorReason(FromGrpcStatus(edge)), "DRAINING");
}

}  // namespace
}  // namespace tilecast::wire
