// tilecast-worker: attaches to a coordinator and renders the tiles it is given. SIGTERM drains
// (queued tiles go back, tiles being rendered finish), a second SIGTERM/SIGINT exits at once.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "common/rpc/logging.h"
#include "common/rpc/port_file.h"
#include "common/rpc/stop_signals.h"
#include "common/sync/sync.h"
#include "worker/worker.h"

int main(int argc, char** argv) {
  tilecast::worker::WorkerOptions o;
  std::string log_level = "info", cache_dir, metrics_port_file;
  double cache_mb = 4096, disk_cache_mb = 10240, texture_cache_mb = 256, reconnect_s = 60,
         drain_s = 120;
  CLI::App app{"tilecast worker: renders tiles for a tilecast coordinator"};
  app.add_option("--coordinator", o.coordinator, "Coordinator HOST:PORT")
      ->envname("TILECAST_COORDINATOR")
      ->required();
  std::string join_token_file;
  app.add_option("--tls-ca", o.security.ca_file,
                 "PEM CA that signed the coordinator's certificate (TLS)")
      ->envname("TILECAST_TLS_CA");
  app.add_option("--tls-cert", o.security.cert_file,
                 "PEM client certificate presented to the coordinator (mutual TLS)")
      ->envname("TILECAST_TLS_CERT");
  app.add_option("--tls-key", o.security.key_file, "PEM private key of --tls-cert")
      ->envname("TILECAST_TLS_KEY");
  app.add_flag("--insecure-plaintext", o.security.insecure_plaintext,
               "Connect without TLS (the join token and scenes in the clear)")
      ->envname("TILECAST_INSECURE_PLAINTEXT");
  app.add_option("--join-token-file", join_token_file,
                 "File holding the worker join token (or env TILECAST_JOIN_TOKEN)")
      ->envname("TILECAST_JOIN_TOKEN_FILE");
  app.add_option("--threads", o.threads, "Render threads (0: one per hardware thread)")
      ->envname("TILECAST_THREADS")
      ->capture_default_str();
  app.add_option("--max-in-flight", o.max_in_flight, "Most tiles held at once")
      ->envname("TILECAST_MAX_IN_FLIGHT")
      ->capture_default_str();
  app.add_option("--cache-mb", cache_mb, "Memory budget for cached scenes (geometry + BVH), MiB")
      ->envname("TILECAST_CACHE_MB")
      ->capture_default_str();
  app.add_option("--cache-dir", cache_dir,
                 "Folder for downloaded scene files "
                 "(default: a temporary folder removed at exit)")
      ->envname("TILECAST_CACHE_DIR");
  app.add_option("--disk-cache-mb", disk_cache_mb,
                 "Bound on the scene files kept in --cache-dir, MiB (least recently used "
                 "deleted first; 0: unbounded)")
      ->envname("TILECAST_DISK_CACHE_MB")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--texture-cache-mb", texture_cache_mb,
                 "Memory for image-texture tiles (OpenImageIO's TextureSystem cache), MiB")
      ->envname("TILECAST_TEXTURE_CACHE_MB")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--name", o.name, "Display name (default: hostname-pid)")
      ->envname("TILECAST_WORKER_NAME");
  app.add_option("--reconnect-timeout", reconnect_s, "Seconds to keep retrying the coordinator")
      ->envname("TILECAST_RECONNECT_TIMEOUT")
      ->capture_default_str();
  app.add_option("--drain-timeout", drain_s, "On SIGTERM, seconds to finish tiles in progress")
      ->envname("TILECAST_DRAIN_TIMEOUT")
      ->capture_default_str();
  app.add_option("--health-listen", o.health_listen,
                 "Serve grpc.health.v1 and reflection on "
                 "HOST:PORT (for container probes)")
      ->envname("TILECAST_HEALTH_LISTEN");
  app.add_option("--metrics-listen", o.metrics_listen,
                 "HOST:PORT serving Prometheus metrics on GET /metrics (plain HTTP, no auth); "
                 "port 0 picks a free port; default: none")
      ->envname("TILECAST_METRICS_LISTEN");
  app.add_option("--metrics-port-file", metrics_port_file,
                 "Write the bound --metrics-listen port to this file once serving")
      ->envname("TILECAST_METRICS_PORT_FILE");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->envname("TILECAST_LOG_LEVEL")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  tilecast::rpc::SetupLogging("worker", log_level, tilecast::rpc::LogStream::kStdout);
  if (!metrics_port_file.empty() && o.metrics_listen.empty()) {
    std::cerr << "tilecast-worker: --metrics-port-file: needs --metrics-listen\n";
    return 1;
  }
  if (!join_token_file.empty()) {
    absl::StatusOr<std::string> token =
        tilecast::rpc::ReadSecretFile(join_token_file, "--join-token-file");
    if (!token.ok()) {
      std::cerr << "tilecast-worker: " << token.status().message() << "\n";
      return 1;
    }
    o.security.token = *token;
  } else if (const char* token = std::getenv("TILECAST_JOIN_TOKEN"); token != nullptr) {
    o.security.token = token;
  }
  if (o.security.insecure_plaintext && o.security.ca_file.empty()) {
    spdlog::warn(
        "event=insecure flag=--insecure-plaintext: connecting to {} without TLS; the "
        "join token and scene files cross the network in the clear",
        o.coordinator);
  }
  o.cache_bytes = int64_t(cache_mb * 1024 * 1024);
  o.cache_dir = cache_dir;
  o.disk_cache_bytes = int64_t(disk_cache_mb * 1024 * 1024);
  o.texture_cache_mb = int(std::ceil(texture_cache_mb));
  o.reconnect_timeout = absl::Seconds(reconnect_s);
  o.drain_timeout = absl::Seconds(drain_s);

  tilecast::rpc::InstallStopSignals();  // Before any thread of ours starts.

  auto worker = tilecast::worker::Worker::Start(o);
  if (!worker.ok()) {
    std::cerr << "tilecast-worker: " << worker.status().message() << "\n";
    return 1;
  }
  tilecast::rpc::WritePortFile(metrics_port_file, (*worker)->metrics_port());
  // The signal thread is never joined (it parks waiting for a signal), so it may call Drain()
  // only while the worker exists: main clears `worker_alive` under the same lock before
  // destroying it.
  tilecast::Mutex worker_lifetime;
  bool worker_alive = true;  // Guarded by worker_lifetime.
  std::thread([&, w = worker->get()] {
    int signal = tilecast::rpc::WaitForStopSignal();
    spdlog::info("event=signal signal={} action=drain", signal);
    {
      tilecast::MutexLock lock(&worker_lifetime);
      if (worker_alive) w->Drain();
    }
    signal = tilecast::rpc::WaitForStopSignal();
    spdlog::warn("event=signal signal={} action=exit", signal);
    std::_Exit(130);
  }).detach();
  absl::Status status = (*worker)->Wait();
  {
    tilecast::MutexLock lock(&worker_lifetime);
    worker_alive = false;
  }
  worker->reset();  // Joins the threads, removes a temporary cache folder.
  if (!status.ok()) {
    std::cerr << "tilecast-worker: " << status.message() << "\n";
    std::_Exit(1);
  }
  spdlog::info("event=worker_exit");
  std::_Exit(0);  // The signal thread is still parked waiting for a signal.
}
