// The tilecast coordinator: accepts jobs from clients, schedules their tiles on the workers
// attached to it, assembles the results and serves the final images (docs/protocol.md).
// No gRPC in this header (pImpl), shaped like TensorStore's CoordinatorServer:
//
//   CoordinatorOptions options;
//   options.listen = "127.0.0.1:0";
//   TILECAST_ASSIGN_OR_RETURN(auto coordinator, Coordinator::Start(options));
//   std::cout << coordinator->port();
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/rpc/security.h"

namespace grpc {
class Channel;  // Only handed through; this header needs no gRPC include.
}  // namespace grpc

namespace tilecast::server {

struct CoordinatorOptions {
  std::string listen = "127.0.0.1:0";  // HOST:PORT; port 0 picks a free port (see port()).
                                       // Empty: no TCP port (in-process channels only).
  // HOST:PORT of WorkerService alone (see worker_port()); `listen` then serves RenderService
  // alone. Empty: both APIs share `listen`.
  std::string worker_listen;
  // TLS of the listeners; tls.client_ca_file (--tls-worker-ca) verifies workers' certificates,
  // required on worker_listen. Plaintext only with tls.insecure_plaintext.
  rpc::ServerSecurity tls;
  // Authentication (server/auth.h): users and worker tokens, or none with no_auth.
  bool no_auth = false;
  std::filesystem::path users_file;
  std::filesystem::path worker_token_file;
  // Uploaded files, the job store (jobs.db) and images; a coordinator started again on the same
  // folder resumes its jobs. Empty: a fresh temp dir, removed at exit.
  std::filesystem::path data_dir;
  bool store_sync_full = false;  // Each store commit waits for the disk (--store-sync full).
  // Pixels, for jobs that leave tile_size at 0; 0: `auto`, AutoTileSize for the worker threads
  // registered when the job is submitted.
  int default_tile_size = 0;
  // `auto` jobs of a scene and image size rendered before are cut by the last one's measured
  // tile costs (server/tile_plan.h, --tile-costs).
  bool tile_costs = true;
  int64_t max_image_pixels = int64_t(1) << 28;  // width * height; RESOURCE_EXHAUSTED above.
  int64_t max_tile_pixels = int64_t(1) << 22;   // One tile must fit one message.
  int64_t max_tiles_per_job = int64_t(1) << 22;
  int64_t max_bundle_bytes = int64_t(2) << 30;  // Per file and per bundle.
  int max_unfinished_jobs = 64;                 // QUEUED + RUNNING; RESOURCE_EXHAUSTED above.
  // Memory held for unfinished jobs (scheduler state, the band of an image being assembled);
  // a job that does not fit is refused with RESOURCE_EXHAUSTED naming the budget.
  int64_t memory_budget_bytes = int64_t(2) << 30;
  // Retention of finished jobs and their images: at most this many, none older than this.
  int retain_jobs = 1000;
  absl::Duration retain_age = absl::Hours(24 * 7);
  absl::Duration heartbeat_timeout = absl::Seconds(6);
  absl::Duration tile_lease = absl::Seconds(120);
  absl::Duration window_target = absl::Milliseconds(50);
  int max_window = 512;
  bool duplicates = true;  // Tail-end speculative duplicates on idle workers.
  int bad_tile_limit = 3;  // Unusable results from one worker in one job before its blocklist.
  absl::Duration tick = absl::Milliseconds(50);  // Expiry checks and progress pushes.
  absl::Duration keepalive_time = absl::Seconds(20);
  absl::Duration keepalive_timeout = absl::Seconds(10);
  std::function<absl::Time()> clock = [] { return absl::Now(); };
  // HOST:PORT serving Prometheus metrics on GET /metrics, plain HTTP (docs/operations.md,
  // "Metrics"); port 0 picks a free port (see metrics_port()). Empty: no metrics endpoint.
  std::string metrics_listen;
  // HOST:PORT serving the web dashboard (docs/dashboard.md), HTTPS with the --tls-cert of the
  // gRPC listeners unless --insecure-plaintext; port 0 picks a free port (see web_port()).
  // Empty: no dashboard.
  std::string web_listen;
  // Appends a JSON line per accepted tile and per ended job (server/tile_trace.h). Empty: none.
  std::filesystem::path tile_trace;
  std::string ToString() const;
};

class Coordinator {
 public:
  static absl::StatusOr<std::unique_ptr<Coordinator>> Start(CoordinatorOptions options);
  ~Coordinator();  // Shuts down (cancels open streams).
  Coordinator(const Coordinator&) = delete;
  Coordinator& operator=(const Coordinator&) = delete;

  int port() const;          // Of `listen`; 0 without one.
  int worker_port() const;   // Of `worker_listen`; port() when the APIs share a listener.
  int metrics_port() const;  // Of `metrics_listen`; 0 without one.
  int web_port() const;      // Of `web_listen`; 0 without one.
  // A channel to this coordinator that stays inside the process (no socket, no kernel): the
  // embedded default connects its worker and client through it.
  std::shared_ptr<grpc::Channel> InProcessChannel();
  // Stops accepting jobs (UNAVAILABLE) and reports NOT_SERVING on health checks.
  void StartDrain();
  // Waits until no job is QUEUED or RUNNING; false on timeout.
  bool WaitIdle(absl::Duration timeout);
  void Shutdown();

  class Impl;  // Internal (coordinator_impl.h).

 private:
  explicit Coordinator(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace tilecast::server
