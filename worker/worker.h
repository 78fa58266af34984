// The tilecast worker: attaches to a coordinator (its address is all it needs), renders the
// tiles it is assigned on a pool of threads over the shared BVH of each cached scene, and
// streams the results back. No gRPC in this header.
//
//   WorkerOptions options;
//   options.coordinator = "10.0.0.5:7070";
//   auto worker = Worker::Start(options);   // Connects in the background.
//   ...  (*worker)->Drain();  (*worker)->Wait();
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/rpc/security.h"

namespace grpc {
class Channel;  // Only handed through; this header needs no gRPC include.
}  // namespace grpc

namespace tilecast::worker {

struct WorkerOptions {
  std::string coordinator;  // HOST:PORT of the coordinator.
  // TLS (or plaintext by name), client certificate and join token for that connection.
  rpc::ClientSecurity security;
  int threads = 0;                         // Render threads; 0: hardware concurrency.
  int max_in_flight = 512;                 // Most tiles held at once (queued + rendering).
  int64_t cache_bytes = int64_t(4) << 30;  // Scene cache budget (geometry + BVH estimate).
  std::filesystem::path cache_dir;         // Downloaded scene files; empty: a temp dir.
  // Bound on the files in cache_dir (least recently used out first); 0: unbounded.
  int64_t disk_cache_bytes = int64_t(10) << 30;
  // Bound on the process's image-texture tile cache (ConfigureTextureCache), MiB.
  int texture_cache_mb = 256;
  std::string name;  // Display name; empty: hostname-pid.
  // Keep retrying to (re)connect this long before giving up (Wait then returns UNAVAILABLE).
  absl::Duration reconnect_timeout = absl::Seconds(60);
  absl::Duration rpc_timeout = absl::Seconds(60);     // Deadline per FetchBlob call.
  absl::Duration drain_timeout = absl::Seconds(120);  // Most time Drain waits for tiles.
  absl::Duration keepalive_time = absl::Seconds(20);
  absl::Duration keepalive_timeout = absl::Seconds(10);
  std::string health_listen;  // Optional HOST:PORT for grpc.health.v1 + reflection.
  // Optional HOST:PORT serving Prometheus metrics on GET /metrics, plain HTTP
  // (docs/operations.md, "Metrics"); port 0 picks a free port (see metrics_port()).
  std::string metrics_listen;
  // Optional open channel to the coordinator, used instead of dialling `coordinator` (which
  // then only names it in logs): the embedded default passes its in-process channel.
  std::shared_ptr<grpc::Channel> channel;
  std::string ToString() const;
};

class Worker {
 public:
  static absl::StatusOr<std::unique_ptr<Worker>> Start(WorkerOptions options);
  ~Worker();  // Stops at once (tiles in progress are abandoned; the coordinator requeues them).
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  // Stops taking tiles, hands queued ones back, finishes those being rendered, then
  // disconnects. Returns at once; Wait() for the end.
  void Drain();
  // Blocks until the worker has drained, stopped, or given up reconnecting.
  absl::Status Wait();
  int health_port() const;   // 0 without health_listen.
  int metrics_port() const;  // 0 without metrics_listen.

  class Impl;  // Internal.

 private:
  explicit Worker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace tilecast::worker
