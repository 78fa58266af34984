// Test harness for the integration suite: starts the real binaries on 127.0.0.1 with free ports,
// and always cleans them up (destructors SIGKILL; children also die with the test process via
// PR_SET_PDEATHSIG). Every wait is bounded.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "client/client.h"
#include "common/rpc/security.h"
#include "common/types/image.h"
#include "common/types/render_settings.h"
#include "tilecast/v1/render_service.grpc.pb.h"

namespace tilecast::testing {

std::filesystem::path MakeTempDir(const std::string& name);

class Process {
 public:
  Process(const std::string& binary, const std::vector<std::string>& args,
          const std::filesystem::path& log);
  ~Process();  // SIGKILL + reap if still running.
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  void Signal(int signal);
  // Exit code (or 128 + signal), or nullopt if it did not end within `timeout`.
  std::optional<int> Wait(absl::Duration timeout);
  bool running();
  std::string log_text() const;

 private:
  pid_t pid_ = -1;
  std::optional<int> status_;
  std::filesystem::path log_;
};

// `timeout` stretched by TILECAST_TEST_TIMEOUT_SCALE (the ThreadSanitizer tier's instrumented
// processes run several times slower). WaitFor and the Cluster's waits apply it themselves.
absl::Duration ScaledTimeout(absl::Duration timeout);
// ScaledTimeout as a flag value in whole seconds, for the timeouts the test's processes keep
// themselves (a worker's --reconnect-timeout, the CLI's --timeout): left unscaled, they expire
// while the stretched waits of the test around them still run.
std::string ScaledSeconds(int seconds);

// Polls `done` every 20 ms until it is true or `timeout` passes.
bool WaitFor(const std::function<bool()>& done, absl::Duration timeout);
// The port a process wrote to its --port-file (or --metrics-port-file), waiting up to 15 s for
// the file; empty if it never appeared.
std::string ReadPortFile(const std::filesystem::path& port_file);

// How a cluster's processes and the test's own stub connect. The default is what the suites
// that are not about security use: every process gets the explicit plaintext / no-auth flags.
struct ClusterSecurity {
  std::vector<std::string> coordinator_flags{"--insecure-plaintext", "--no-auth"};
  std::vector<std::string> worker_flags{"--insecure-plaintext"};
  std::vector<std::string> cli_flags{"--insecure-plaintext"};
  rpc::ClientSecurity stub = rpc::ClientSecurity::Plaintext();
  // Serve the worker API on its own port (--worker-listen); workers dial worker_address().
  bool separate_worker_port = false;
};

// A coordinator and workers, all real processes.
class Cluster {
 public:
  explicit Cluster(std::vector<std::string> coordinator_flags = {}, ClusterSecurity security = {});
  ~Cluster();

  const std::string& address() const { return address_; }
  // Where workers attach: address(), or the --worker-listen port if separate.
  const std::string& worker_address() const { return worker_address_; }
  const ClusterSecurity& security() const { return security_; }
  Process& coordinator() { return *coordinator_; }
  // SIGKILL of the coordinator (no drain, no flush), waiting until it is gone.
  void KillCoordinator();
  // Starts the coordinator again with the same flags on the same port(s) and, unless
  // `fresh_data_dir`, the same --data-dir (as an operator restarting it would); workers and the
  // test's stub reconnect by themselves. False if it did not come up on the same port in time.
  bool RestartCoordinator(bool fresh_data_dir = false);
  // Starts a worker; returns its index in workers().
  int AddWorker(int threads = 1, std::vector<std::string> flags = {});
  Process& worker(int i) { return *workers_.at(size_t(i)); }
  // Waits until the coordinator lists `n` workers.
  bool WaitForWorkers(int n, absl::Duration timeout = absl::Seconds(10));

  v1::RenderService::Stub& stub() { return *stub_; }
  absl::StatusOr<v1::JobStatus> GetJob(const std::string& job_id);
  absl::StatusOr<v1::ListWorkersResponse> ListWorkers();
  // Polls until the job has at least one finished tile.
  bool WaitForFirstTile(const std::string& job_id, absl::Duration timeout = absl::Seconds(30));
  // Polls until the job is in a terminal state.
  absl::StatusOr<v1::JobStatus> WaitForJob(const std::string& job_id,
                                           absl::Duration timeout = absl::Seconds(60));
  // The coordinator's counters (ListWorkers().stats()); a failed call yields all zeros.
  v1::CoordinatorStats Stats();
  // Sum of the counters that every listed worker last reported in a heartbeat.
  v1::WorkerCounters WorkerTotals();
  // The listed worker whose --name is `name`, if it is listed.
  std::optional<v1::WorkerStatus> FindWorker(const std::string& name);
  const std::filesystem::path& dir() const { return dir_; }
  std::string Logs() const;  // All process logs, for failure messages.
  // Runs the tilecast CLI with `args` (plus --coordinator and security().cli_flags); returns its
  // exit code and puts what it printed (stdout and stderr) into `output`.
  int RunCli(const std::vector<std::string>& args, std::string* output = nullptr);

 private:
  std::filesystem::path dir_;
  std::unique_ptr<Process> coordinator_;
  std::vector<std::string> coordinator_args_;  // With the bound ports, for restarts.
  std::vector<std::filesystem::path> coordinator_logs_;
  int data_dirs_ = 0;
  std::vector<std::unique_ptr<Process>> workers_;
  std::string address_;
  std::string worker_address_;
  ClusterSecurity security_;
  std::unique_ptr<v1::RenderService::Stub> stub_;
  int cli_runs_ = 0;
};

// The reference: the core rendering the scene alone in this process. `stats`, when given,
// receives the core's ray counts for the whole frame.
absl::StatusOr<Image> RenderLocally(const std::filesystem::path& scene, int width, int height,
                                    int spp, int max_depth, int light_samples = 0,
                                    uint32_t seed = 0, RenderStats* stats = nullptr);
// The same with every setting given, the pixel filter included.
absl::StatusOr<Image> RenderLocally(const std::filesystem::path& scene,
                                    const RenderSettings& settings, RenderStats* stats = nullptr);
// Bitwise comparison; empty string when equal, else a description of the first difference.
std::string CompareBits(const Image& expected, const Image& actual);
// One raw UploadBlob of `data` under its own digest, declaring `declared_size` bytes (default:
// the real size), with a 10 s deadline.
grpc::Status Upload(v1::RenderService::Stub& stub, const std::string& data,
                    int64_t declared_size = -1);
// One raw SubmitJob with a 10 s deadline; `job_id`, when given, receives the job's id.
grpc::Status Submit(v1::RenderService::Stub& stub, const v1::SubmitJobRequest& request,
                    std::string* job_id = nullptr);
// CLI-library call options for the cluster's coordinator, with its default security.
client::CallOptions Call(const Cluster& cluster);
// Asserts the job COMPLETED, fetches its EXR and compares it bit for bit with the local render of
// the settings the job reports.
void ExpectSameAsLocal(Cluster& cluster, const std::string& job_id,
                       const std::filesystem::path& scene);
// Writes a small self-contained scene (spheres, a mesh file, point + area light) into `dir`.
std::filesystem::path WriteTestScene(const std::filesystem::path& dir);
std::filesystem::path SourceDir();
std::string ClientBinary();

}  // namespace tilecast::testing
