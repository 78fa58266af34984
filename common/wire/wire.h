// The one place where tilecast.v1 protos and tilecast's own value types meet: every conversion
// between them, and the mapping of errors (absl::Status inside, grpc::Status on the wire). The
// coordinator, the worker and the CLI all convert through here, so a field is added or dropped
// in one place only.
#pragma once

#include <grpcpp/support/status.h>

#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "common/types/image.h"
#include "common/types/image_format.h"
#include "common/types/job_state.h"
#include "common/types/render_settings.h"
#include "common/types/tile_codec.h"
#include "google/protobuf/duration.pb.h"
#include "google/protobuf/timestamp.pb.h"
#include "tilecast/v1/types.pb.h"

namespace tilecast::wire {

// ---- Errors --------------------------------------------------------------------------------

// Reasons carried as tilecast.v1.ErrorInfo (proto/tilecast/v1/errors.proto).
inline constexpr std::string_view kReasonDraining = "DRAINING";

// `status` with a machine-readable reason attached (kept through ToGrpcStatus/FromGrpcStatus).
absl::Status WithReason(absl::Status status, std::string_view reason);
// The reason attached to `status`, or "" when there is none.
std::string ErrorReason(const absl::Status& status);

// Text for a proto3 `string` field: protobuf refuses to parse a message whose string field is
// not UTF-8, so one such field would lose the whole message (a worker's job failure quoting a
// mesh file's bytes would break its stream). Valid UTF-8 is kept as is; anything else is
// C-escaped ("\xff").
std::string ProtoSafeText(absl::string_view text);

// The one place an absl::Status becomes a grpc::Status (the codes share numbering); a reason
// travels in the status details.
grpc::Status ToGrpcStatus(const absl::Status& status);
// And back, on the client side, reason included.
absl::Status FromGrpcStatus(const grpc::Status& status);

// ---- Values --------------------------------------------------------------------------------

TileRect FromProto(const v1::PixelRect& rect);
v1::PixelRect ToProto(const TileRect& rect);

RenderStats FromProto(const v1::RayStats& stats);
v1::RayStats ToProto(const RenderStats& stats);

v1::PixelFilterType ToProto(PixelFilterType type);
// The type and radius, plus sigma for a Gaussian and b, c for Mitchell (the other types' unused
// parameters are left out, so FromProto takes the message back). No range checks.
v1::PixelFilter ToProto(const PixelFilter& filter);
// INVALID_ARGUMENT naming "<field>.type" for UNSPECIFIED or a value outside the enum (a filter
// that is sent must say which), and "<field>.sigma" / ".b" / ".c" for a parameter of another
// type. Absent sigma, b, c keep PixelFilter's defaults. Ranges are ValidatePixelFilter's.
absl::StatusOr<PixelFilter> FromProto(const v1::PixelFilter& filter,
                                      std::string_view field = "settings.filter");

// Every field, max_depth and filter always present. No validation: see ValidateRenderSettings.
v1::RenderSettings ToProto(const RenderSettings& settings);
// Every field; an absent max_depth reads as 0 and an absent filter, or one the PixelFilter
// FromProto rejects, as the box (the coordinator rejects those before they get here).
RenderSettings FromProto(const v1::RenderSettings& settings);

v1::TilePrecision ToProto(TilePrecision precision);
// UNSPECIFIED is FLOAT32 (proto default); a value outside the enum (proto3 enums are open) is
// INVALID_ARGUMENT naming `field`.
absl::StatusOr<TilePrecision> FromProto(v1::TilePrecision precision,
                                        std::string_view field = "tile_precision");

v1::ImageFormat ToProto(ImageFormat format);
// UNSPECIFIED or a value outside the enum is INVALID_ARGUMENT naming `field`.
absl::StatusOr<ImageFormat> FromProto(v1::ImageFormat format, std::string_view field = "format");

v1::JobState ToProto(JobState state);
// UNSPECIFIED or a value outside the enum is INVALID_ARGUMENT naming `field`.
absl::StatusOr<JobState> FromProto(v1::JobState state, std::string_view field = "state");

google::protobuf::Timestamp ToProto(absl::Time time);
absl::Time FromProto(const google::protobuf::Timestamp& time);
google::protobuf::Duration ToProto(absl::Duration duration);
absl::Duration FromProto(const google::protobuf::Duration& duration);

}  // namespace tilecast::wire
