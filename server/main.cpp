// tilecast-coordinator: splits jobs into tiles, schedules them on attached workers, assembles
// and serves the images. Flags also read TILECAST_* environment variables (see --help).
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <iostream>

#include "absl/strings/numbers.h"
#include "common/rpc/logging.h"
#include "common/rpc/port_file.h"
#include "common/rpc/stop_signals.h"
#include "server/coordinator.h"

int main(int argc, char** argv) {
  tilecast::server::CoordinatorOptions o;
  std::string port_file, worker_port_file, metrics_port_file, web_port_file, log_level = "info",
                                                                             data_dir;
  double heartbeat_s = 6, lease_s = 120, drain_s = 300, max_bundle_mb = 2048;
  double memory_budget_mb = 2048, retain_hours = 24 * 7;
  std::string store_sync = "normal";
  bool no_duplicates = false;
  CLI::App app{"tilecast coordinator: schedules render tiles on the workers that attach to it"};
  app.add_option("--listen", o.listen, "HOST:PORT to serve on; port 0 picks a free port")
      ->envname("TILECAST_LISTEN")
      ->capture_default_str();
  app.add_option("--worker-listen", o.worker_listen,
                 "HOST:PORT serving the worker API alone (--listen then serves only the client "
                 "API); default: both APIs on --listen")
      ->envname("TILECAST_WORKER_LISTEN");
  app.add_option("--port-file", port_file, "Write the bound port to this file once serving")
      ->envname("TILECAST_PORT_FILE");
  app.add_option("--worker-port-file", worker_port_file,
                 "Write the bound --worker-listen port to this file once serving")
      ->envname("TILECAST_WORKER_PORT_FILE");
  app.add_option("--tls-cert", o.tls.cert_file, "PEM certificate chain served on every listener")
      ->envname("TILECAST_TLS_CERT");
  app.add_option("--tls-key", o.tls.key_file, "PEM private key of --tls-cert")
      ->envname("TILECAST_TLS_KEY");
  app.add_option("--tls-worker-ca", o.tls.client_ca_file,
                 "PEM CA of worker client certificates: mutual TLS, a verified certificate is a "
                 "worker credential (required on --worker-listen)")
      ->envname("TILECAST_TLS_WORKER_CA");
  app.add_flag("--insecure-plaintext", o.tls.insecure_plaintext,
               "Serve without TLS (tokens, scenes and images in the clear)")
      ->envname("TILECAST_INSECURE_PLAINTEXT");
  app.add_option("--users-file", o.users_file,
                 "JSON users: name, role (user|admin), token_sha256 (docs/security.md)")
      ->envname("TILECAST_USERS_FILE");
  app.add_option("--worker-token-file", o.worker_token_file,
                 "SHA-256 hashes of worker join tokens, one per line")
      ->envname("TILECAST_WORKER_TOKEN_FILE");
  app.add_flag("--no-auth", o.no_auth,
               "Accept every client and worker without a credential; every job visible to all")
      ->envname("TILECAST_NO_AUTH");
  app.add_option(
         "--data-dir", data_dir,
         "Folder for uploaded scene files, the job store (jobs.db) and images; a coordinator "
         "started again on it resumes its jobs (default: a temporary folder removed at "
         "exit)")
      ->envname("TILECAST_DATA_DIR");
  std::string default_tile = "auto";
  app.add_option("--default-tile", default_tile,
                 "Tile size in pixels for jobs that do not choose one, or auto (sized from the "
                 "image and the registered worker threads)")
      ->envname("TILECAST_DEFAULT_TILE")
      ->capture_default_str();
  std::string tile_costs = "on";
  app.add_option("--tile-costs", tile_costs,
                 "on: an auto job of a scene and size rendered before has the tiles that cost "
                 "most then cut smaller and sent first; off: auto's grid only")
      ->envname("TILECAST_TILE_COSTS")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  app.add_option("--max-image-pixels", o.max_image_pixels, "Largest width*height accepted")
      ->envname("TILECAST_MAX_IMAGE_PIXELS")
      ->capture_default_str();
  app.add_option("--max-bundle-mb", max_bundle_mb, "Largest scene bundle accepted, MiB")
      ->envname("TILECAST_MAX_BUNDLE_MB")
      ->capture_default_str();
  app.add_option("--max-queued-jobs", o.max_unfinished_jobs, "Most QUEUED+RUNNING jobs at once")
      ->envname("TILECAST_MAX_QUEUED_JOBS")
      ->capture_default_str();
  app.add_option("--memory-budget-mb", memory_budget_mb,
                 "Memory held for unfinished jobs, MiB; a job that does not fit is refused")
      ->envname("TILECAST_MEMORY_BUDGET_MB")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--retain-jobs", o.retain_jobs,
                 "Finished jobs (and their images) kept; the oldest beyond are removed")
      ->envname("TILECAST_RETAIN_JOBS")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--retain-hours", retain_hours,
                 "Hours a finished job (and its image) is kept after it ended")
      ->envname("TILECAST_RETAIN_HOURS")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--store-sync", store_sync,
                 "normal: a killed coordinator loses nothing; full: nor does a power loss "
                 "(each commit waits for the disk)")
      ->envname("TILECAST_STORE_SYNC")
      ->check(CLI::IsMember({"normal", "full"}))
      ->capture_default_str();
  app.add_option("--heartbeat-timeout", heartbeat_s,
                 "Seconds of worker silence before its "
                 "tiles are reassigned")
      ->envname("TILECAST_HEARTBEAT_TIMEOUT")
      ->capture_default_str();
  app.add_option("--tile-lease", lease_s, "Seconds a worker has to return a tile")
      ->envname("TILECAST_TILE_LEASE")
      ->capture_default_str();
  app.add_flag("--no-duplicates", no_duplicates,
               "Do not re-dispatch straggling tiles to idle "
               "workers at the end of a job")
      ->envname("TILECAST_NO_DUPLICATES");
  app.add_option("--bad-tile-limit", o.bad_tile_limit,
                 "Unusable tile results one worker may send in one job before it is "
                 "blocklisted for that job")
      ->envname("TILECAST_BAD_TILE_LIMIT")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--drain-timeout", drain_s, "On SIGTERM, seconds to let running jobs finish")
      ->envname("TILECAST_DRAIN_TIMEOUT")
      ->capture_default_str();
  app.add_option("--tile-trace", o.tile_trace,
                 "Append a JSON line per accepted tile and per ended job to this file (who "
                 "rendered what, when, how long; read by bench/loadtest)")
      ->envname("TILECAST_TILE_TRACE");
  app.add_option("--metrics-listen", o.metrics_listen,
                 "HOST:PORT serving Prometheus metrics on GET /metrics (plain HTTP, no auth); "
                 "port 0 picks a free port; default: none")
      ->envname("TILECAST_METRICS_LISTEN");
  app.add_option("--metrics-port-file", metrics_port_file,
                 "Write the bound --metrics-listen port to this file once serving")
      ->envname("TILECAST_METRICS_PORT_FILE");
  app.add_option("--web-listen", o.web_listen,
                 "HOST:PORT serving the web dashboard (HTTPS with --tls-cert, the same users and "
                 "tokens); port 0 picks a free port; default: none")
      ->envname("TILECAST_WEB_LISTEN");
  app.add_option("--web-port-file", web_port_file,
                 "Write the bound --web-listen port to this file once serving")
      ->envname("TILECAST_WEB_PORT_FILE");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->envname("TILECAST_LOG_LEVEL")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (default_tile == "auto") {
    o.default_tile_size = 0;
  } else if (!absl::SimpleAtoi(default_tile, &o.default_tile_size) || o.default_tile_size < 1) {
    std::cerr << "tilecast-coordinator: --default-tile: '" << default_tile
              << "' is not a positive integer or auto\n";
    return 1;
  }
  tilecast::rpc::SetupLogging("coordinator", log_level, tilecast::rpc::LogStream::kStdout);
  if (!metrics_port_file.empty() && o.metrics_listen.empty()) {
    std::cerr << "tilecast-coordinator: --metrics-port-file: needs --metrics-listen\n";
    return 1;
  }
  if (!web_port_file.empty() && o.web_listen.empty()) {
    std::cerr << "tilecast-coordinator: --web-port-file: needs --web-listen\n";
    return 1;
  }
  o.tile_costs = tile_costs == "on";
  o.data_dir = data_dir;
  o.max_bundle_bytes = int64_t(max_bundle_mb * 1024 * 1024);
  o.heartbeat_timeout = absl::Seconds(heartbeat_s);
  o.tile_lease = absl::Seconds(lease_s);
  o.duplicates = !no_duplicates;
  o.memory_budget_bytes = int64_t(memory_budget_mb * 1024 * 1024);
  o.retain_age = absl::Seconds(retain_hours * 3600);
  o.store_sync_full = store_sync == "full";

  // Signals are taken by this thread; set up before gRPC starts its threads.
  tilecast::rpc::InstallStopSignals();

  auto coordinator = tilecast::server::Coordinator::Start(o);
  if (!coordinator.ok()) {
    spdlog::error("event=start_failed error=\"{}\"", std::string(coordinator.status().message()));
    std::cerr << "tilecast-coordinator: " << coordinator.status().message() << "\n";
    return 1;
  }
  std::cout << "tilecast-coordinator listening port=" << (*coordinator)->port()
            << " worker_port=" << (*coordinator)->worker_port()
            << " metrics_port=" << (*coordinator)->metrics_port()
            << " web_port=" << (*coordinator)->web_port() << std::endl;
  // --port-file last: once it exists, the others do too.
  tilecast::rpc::WritePortFile(worker_port_file, (*coordinator)->worker_port());
  tilecast::rpc::WritePortFile(metrics_port_file, (*coordinator)->metrics_port());
  tilecast::rpc::WritePortFile(web_port_file, (*coordinator)->web_port());
  tilecast::rpc::WritePortFile(port_file, (*coordinator)->port());
  const int signal = tilecast::rpc::WaitForStopSignal();
  spdlog::info("event=signal signal={} drain_timeout_s={}", signal, drain_s);
  (*coordinator)->StartDrain();
  const bool idle = (*coordinator)->WaitIdle(absl::Seconds(drain_s));
  if (!idle) spdlog::warn("event=drain_timeout");
  absl::SleepFor(absl::Milliseconds(300));  // Watchers receive the final states.
  (*coordinator)->Shutdown();
  return idle ? 0 : 2;
}
