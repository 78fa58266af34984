// Client operations of the tilecast CLI, usable from tests and benchmarks too. No gRPC in this
// header: every call takes the coordinator address and returns absl types.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "client/retry.h"
#include "common/rpc/security.h"
#include "common/types/pixel_filter.h"
#include "common/types/tile_codec.h"

namespace grpc {
class Channel;  // Only handed through; this header needs no gRPC include.
}  // namespace grpc

namespace tilecast::client {

struct JobRequest {
  std::filesystem::path scene;
  // Unset: the quality preset's value if `quality` is set, else the scene's default.
  std::optional<int> width, height, spp, max_depth, light_samples;
  std::optional<float> min_ray_weight;  // Unset: the preset's value if `quality` is set, else 0.
  std::string quality;                  // Preset name (draft, preview, final) or empty.
  // Pixel filter. Unset filter: the scene's "render.filter" (the box when it has none); set, it
  // replaces the scene's filter whole. The parameters override those of the filter in effect
  // and must belong to its type (sigma: gaussian; b, c: mitchell).
  std::optional<PixelFilterType> filter;
  std::optional<double> filter_radius, filter_sigma, filter_b, filter_c;
  int tile_size = 0;  // 0: the coordinator's default.
  int priority = 0;
  uint32_t seed = 0;
  std::string format = "exr";  // exr, png, tiff, jpeg.
  std::string label;
  // Encoding of tile pixels on the wire; float16 halves the bytes (docs/protocol.md).
  TilePrecision tile_precision = TilePrecision::kFloat32;
};

struct UploadStats {
  int files = 0;           // Files in the bundle.
  int files_uploaded = 0;  // Files the coordinator did not have.
  int64_t bytes_uploaded = 0;
};

struct Submitted {
  std::string job_id;
  UploadStats upload;
  int width = 0, height = 0, spp = 0;
};

// A progress snapshot, as the CLI shows it.
struct Progress {
  std::string job_id;
  std::string state;  // QUEUED, RUNNING, COMPLETED, FAILED, CANCELLED.
  std::string error;
  int64_t tiles_done = 0, tiles_total = 0;
  uint64_t rays = 0;
  double rays_per_second = 0;
  double eta_seconds = -1;  // -1: unknown.
  double elapsed_seconds = 0;
  int queue_position = -1;
};

struct CallOptions {
  std::string coordinator;       // HOST:PORT.
  rpc::ClientSecurity security;  // TLS roots (or plaintext by name) and the user's token.
  // Optional open channel, used instead of dialling `coordinator` (the embedded default's
  // in-process channel).
  std::shared_ptr<grpc::Channel> channel;
  absl::Duration rpc_timeout = absl::Seconds(30);  // Unary calls and each upload.
  absl::Duration wait_timeout = absl::Hours(24);   // Watching a job.
  // A coordinator that is unavailable (restarting, unreachable) is retried with this back-off
  // for up to retry.timeout per outage (docs/operations.md#riding-through-a-restart).
  RetryPolicy retry;
  // Told before each wait between attempts (the CLI prints a line); may be empty.
  std::function<void(const absl::Status&, absl::Duration)> on_retry;
};

// Bundles the scene with its dependencies, uploads what the coordinator lacks, and submits.
// An unavailable coordinator is retried (uploads and SubmitJob again) within
// min(retry.timeout, wait_timeout), always with the same random request_id, so a submission
// the coordinator took before it went away is returned rather than created twice.
absl::StatusOr<Submitted> Submit(const CallOptions& call, const JobRequest& request);
// Streams progress until the job ends; returns its last snapshot. A broken stream is opened
// again (within wait_timeout, each outage within retry.timeout); NOT_FOUND after such a
// reconnect means the coordinator came back without the job.
absl::StatusOr<Progress> Watch(const CallOptions& call, const std::string& job_id,
                               const std::function<void(const Progress&)>& on_progress);
// Writes the image to `out` via a temp file beside it (renamed at the end, so a failed fetch
// never leaves a partial image under that name); a broken stream resumes at the bytes written.
absl::Status FetchImage(const CallOptions& call, const std::string& job_id,
                        const std::filesystem::path& out);
absl::StatusOr<Progress> Cancel(const CallOptions& call, const std::string& job_id);
// Human-readable tables / key=value lines. These reads retry an unavailable coordinator too;
// ListJobs follows next_page_token to list every job.
absl::StatusOr<std::string> DescribeJob(const CallOptions& call, const std::string& job_id);
absl::StatusOr<std::string> ListJobs(const CallOptions& call);
absl::StatusOr<std::string> ListWorkers(const CallOptions& call);

// Asks a server's grpc.health.v1 service (the coordinator, or a worker's --health-listen) for
// `service` ("" is the whole server) and returns the answer's name: SERVING, NOT_SERVING,
// SERVICE_UNKNOWN or UNKNOWN. A server that cannot be reached within `timeout` is an error.
// Health needs TLS (or plaintext by name) but no token (docs/security.md).
absl::StatusOr<std::string> CheckHealth(const std::string& address,
                                        const rpc::ClientSecurity& security,
                                        const std::string& service, absl::Duration timeout);

// The CLI (`tilecast --help`); returns the process exit code.
int RunCli(int argc, char** argv);

}  // namespace tilecast::client
