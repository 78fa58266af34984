// Helpers shared by the coordinator, the worker and the CLI at the gRPC edge: status mapping,
// channel/server settings, SHA-256 digests, conversions between proto and core types, logging.
// Only service code includes this; the renderer core never does.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "tilecast/v1/types.pb.h"
#include "worker/core/image.h"
#include "worker/core/render.h"
#include "worker/core/tile_codec.h"

namespace tilecast::rpc {

// The one place an absl::Status becomes a grpc::Status (the codes share numbering).
grpc::Status ToGrpcStatus(const absl::Status& status);
// And back, on the client side.
absl::Status FromGrpcStatus(const grpc::Status& status);

inline constexpr int kMaxMessageBytes = 96 << 20;  // Whole-image tiles up to 4 Mpixel fit.
inline constexpr int64_t kChunkBytes = 1 << 20;    // Upload/download chunk size.

// Keepalive and message-size settings, set once here for every server and channel.
struct KeepaliveOptions {
  absl::Duration time = absl::Seconds(20);     // Ping after this much idle time.
  absl::Duration timeout = absl::Seconds(10);  // Drop the connection if the ping is not acked.
};
void ConfigureServer(grpc::ServerBuilder& builder, const KeepaliveOptions& keepalive);
// Message sizes, keepalive and reconnect backoff of every client channel.
grpc::ChannelArguments ChannelArgumentsFor(const KeepaliveOptions& keepalive);
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address,
                                           const KeepaliveOptions& keepalive = {});
// Deadline helper: now + timeout.
std::chrono::system_clock::time_point DeadlineAfter(absl::Duration timeout);

// Lowercase hex SHA-256.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void Update(const void* data, size_t size);
  std::string HexDigest();  // Finalises; call once.

 private:
  void* ctx_;
};
std::string Sha256Hex(std::string_view bytes);
absl::StatusOr<std::string> Sha256File(const std::filesystem::path& path);
bool IsHexDigest(std::string_view digest);

// The bundle digest: SHA-256 over "scene_path\n" then "path\0digest\0size\n" per file, sorted by
// path. Independent of the order of `files`.
std::string BundleDigest(const v1::SceneBundle& bundle);

TileRect FromProto(const v1::PixelRect& rect);
v1::PixelRect ToProto(const TileRect& rect);
void ToProto(const RenderStats& stats, v1::RayStats* out);
RenderStats FromProto(const v1::RayStats& stats);
v1::TilePrecision ToProto(TilePrecision precision);
// UNSPECIFIED is FLOAT32 (proto default); a value outside the enum (proto3 enums are open) is
// INVALID_ARGUMENT naming `field`.
absl::StatusOr<TilePrecision> TilePrecisionFromProto(v1::TilePrecision precision,
                                                     std::string_view field = "tile_precision");

// Sets the default spdlog logger to one-line key=value records on stderr:
//   ts=2024-05-01T12:00:00.123 level=info comp=coordinator msg="job submitted" job=job-000001
void SetupLogging(const std::string& component, const std::string& level);

}  // namespace tilecast::rpc
