// Fuzzes the proto <-> value conversions of common/wire on arbitrary parsed messages. The first
// byte picks the message; the rest is parsed as it (unparsable bytes are skipped: protobuf
// rejects them before tilecast sees them). Each conversion must not crash or hit UB, and a
// value that came from the wire survives ToProto -> FromProto unchanged. The status mapping
// takes arbitrary error details, as a client gets them from any server.
#include <cstdint>
#include <cstring>
#include <string>

#include "common/wire/wire.h"
#include "tests/fuzz/fuzz_support.h"
#include "tilecast/v1/errors.pb.h"

namespace {

namespace wire = tilecast::wire;
namespace v1 = tilecast::v1;

template <typename Message>
bool Parse(std::string_view bytes, Message* message) {
  return message->ParseFromArray(bytes.data(), int(bytes.size()));
}

// The next 4 bytes as an int (zeros past the end), for enum values.
int32_t TakeInt(std::string_view* bytes) {
  uint32_t value = 0;
  const size_t n = std::min(bytes->size(), sizeof(value));
  std::memcpy(&value, bytes->data(), n);
  bytes->remove_prefix(n);
  return int32_t(value);
}

void FuzzStatus(std::string_view bytes) {
  // gRPC hands the application only codes 0..16 (unknown ones arrive as UNKNOWN), and
  // grpc::StatusCode may not hold anything else.
  const int code = int(uint32_t(TakeInt(&bytes)) % 17);
  const size_t message_size = bytes.empty() ? 0 : uint8_t(bytes[0]) % (bytes.size());
  if (!bytes.empty()) bytes.remove_prefix(1);
  const std::string message(bytes.substr(0, message_size));
  const std::string details(bytes.substr(std::min(message_size, bytes.size())));
  const grpc::Status received(static_cast<grpc::StatusCode>(code), message, details);
  const absl::Status status = wire::FromGrpcStatus(received);
  TILECAST_FUZZ_CHECK(status.ok() == received.ok(), "ok-ness changed for code %d", code);
  if (status.ok()) return;
  const std::string reason = wire::ErrorReason(status);
  const absl::Status again = wire::FromGrpcStatus(wire::ToGrpcStatus(status));
  TILECAST_FUZZ_CHECK(again.code() == status.code() && again.message() == status.message(),
                      "code %d or message changed through ToGrpcStatus", code);
  TILECAST_FUZZ_CHECK(wire::ErrorReason(again) == reason, "reason \"%s\" changed to \"%s\"",
                      reason.c_str(), wire::ErrorReason(again).c_str());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 7) {
    case 0: {
      v1::PixelRect rect;
      if (!Parse(bytes, &rect)) return 0;
      const tilecast::TileRect value = wire::FromProto(rect);
      TILECAST_FUZZ_CHECK(wire::FromProto(wire::ToProto(value)) == value, "PixelRect changed");
      break;
    }
    case 1: {
      v1::RayStats stats;
      if (!Parse(bytes, &stats)) return 0;
      const tilecast::RenderStats value = wire::FromProto(stats);
      const tilecast::RenderStats again = wire::FromProto(wire::ToProto(value));
      TILECAST_FUZZ_CHECK(again.primary_rays == value.primary_rays &&
                              again.shadow_rays == value.shadow_rays &&
                              again.secondary_rays == value.secondary_rays &&
                              again.clamped_samples == value.clamped_samples,
                          "RayStats changed");
      break;
    }
    case 2: {
      v1::RenderSettings settings;
      if (!Parse(bytes, &settings)) return 0;
      const tilecast::RenderSettings value = wire::FromProto(settings);
      const tilecast::RenderSettings again = wire::FromProto(wire::ToProto(value));
      TILECAST_FUZZ_CHECK(again.width == value.width && again.height == value.height &&
                              again.spp == value.spp && again.max_depth == value.max_depth &&
                              again.light_samples == value.light_samples &&
                              again.seed == value.seed,
                          "RenderSettings changed");
      // Validation must answer for any values, without overflow.
      (void)tilecast::ValidateRenderSettings(value);
      break;
    }
    case 3: {
      const auto precision = wire::FromProto(static_cast<v1::TilePrecision>(TakeInt(&bytes)));
      if (precision.ok()) {
        TILECAST_FUZZ_CHECK(*wire::FromProto(wire::ToProto(*precision)) == *precision,
                            "TilePrecision changed");
      }
      const auto format = wire::FromProto(static_cast<v1::ImageFormat>(TakeInt(&bytes)));
      if (format.ok()) {
        TILECAST_FUZZ_CHECK(*wire::FromProto(wire::ToProto(*format)) == *format,
                            "ImageFormat changed");
      }
      const auto state = wire::FromProto(static_cast<v1::JobState>(TakeInt(&bytes)));
      if (state.ok()) {
        TILECAST_FUZZ_CHECK(*wire::FromProto(wire::ToProto(*state)) == *state, "JobState changed");
      }
      break;
    }
    case 4: {
      google::protobuf::Timestamp timestamp;
      if (!Parse(bytes, &timestamp)) return 0;
      const google::protobuf::Timestamp again = wire::ToProto(wire::FromProto(timestamp));
      // Exact within what both sides represent: 1970 up to nanoseconds that fit an int64.
      if (timestamp.seconds() >= 0 && timestamp.seconds() < 9'000'000'000 &&
          timestamp.nanos() >= 0 && timestamp.nanos() < 1'000'000'000) {
        TILECAST_FUZZ_CHECK(
            again.seconds() == timestamp.seconds() && again.nanos() == timestamp.nanos(),
            "Timestamp %lld.%09d changed", (long long)timestamp.seconds(), int(timestamp.nanos()));
      }
      break;
    }
    case 5: {
      google::protobuf::Duration duration;
      if (!Parse(bytes, &duration)) return 0;
      const absl::Duration value = wire::FromProto(duration);
      (void)wire::FromProto(wire::ToProto(value));
      break;
    }
    case 6:
      FuzzStatus(bytes);
      break;
  }
  return 0;
}
