#include "tests/integration/harness.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/wire/wire.h"
#include "worker/core/render.h"
#include "worker/image/image_io.h"
#include "worker/image/texture_images.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::testing {

namespace fs = std::filesystem;

fs::path SourceDir() { return TILECAST_SOURCE_DIR; }
std::string ClientBinary() { return TILECAST_CLIENT_BIN; }

fs::path MakeTempDir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() /
      absl::StrCat("tilecast-it-", name, "-", getpid(), "-", absl::ToUnixMicros(absl::Now()));
  fs::create_directories(dir);
  return dir;
}

Process::Process(const std::string& binary, const std::vector<std::string>& args,
                 const fs::path& log)
    : log_(log) {
  std::vector<std::string> argv_storage{binary};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = getpid();
  pid_ = fork();
  if (pid_ == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);  // Die with the test, even if it crashes.
    if (getppid() != parent) _exit(127);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    // The test blocks nothing, but make sure signals are default in the child.
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    execv(binary.c_str(), argv.data());
    _exit(127);
  }
}

Process::~Process() {
  if (pid_ > 0 && !status_) {
    kill(pid_, SIGKILL);
    kill(pid_, SIGCONT);
    Wait(absl::Seconds(10));
  }
}

void Process::Signal(int signal) {
  if (pid_ > 0 && !status_) kill(pid_, signal);
}

std::optional<int> Process::Wait(absl::Duration timeout) {
  if (status_) return status_;
  const absl::Time deadline = absl::Now() + timeout;
  while (true) {
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return status_;
    }
    if (r < 0 || absl::Now() > deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

bool Process::running() { return !Wait(absl::ZeroDuration()).has_value(); }

std::string Process::log_text() const {
  std::ifstream in(log_);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// TILECAST_TEST_TIMEOUT_SCALE stretches every bounded wait: the ThreadSanitizer tier runs
// instrumented processes several times slower (deploy/run-tests.sh sets it there).
absl::Duration ScaledTimeout(absl::Duration timeout) {
  const char* scale = std::getenv("TILECAST_TEST_TIMEOUT_SCALE");
  const double factor = scale == nullptr ? 1.0 : std::max(1.0, std::atof(scale));
  return timeout * factor;
}

std::string ScaledSeconds(int seconds) {
  return std::to_string(
      absl::ToInt64Seconds(absl::Ceil(ScaledTimeout(absl::Seconds(seconds)), absl::Seconds(1))));
}

bool WaitFor(const std::function<bool()>& done, absl::Duration timeout) {
  const absl::Time deadline = absl::Now() + ScaledTimeout(timeout);
  while (absl::Now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return done();
}

std::string ReadPortFile(const fs::path& port_file) {
  std::string port;
  WaitFor(
      [&] {
        std::ifstream in(port_file);
        return bool(in >> port);
      },
      absl::Seconds(15));
  return port;
}

Cluster::Cluster(std::vector<std::string> coordinator_flags, ClusterSecurity security)
    : dir_(MakeTempDir("cluster")), security_(std::move(security)) {
  const fs::path port_file = dir_ / "coordinator.port";
  const fs::path worker_port_file = dir_ / "coordinator.worker-port";
  std::vector<std::string> args{"--listen",         "127.0.0.1:0", "--port-file",
                                port_file.string(), "--data-dir",  (dir_ / "data").string()};
  if (security_.separate_worker_port) {
    args.insert(args.end(), {"--worker-listen", "127.0.0.1:0", "--worker-port-file",
                             worker_port_file.string()});
  }
  args.insert(args.end(), security_.coordinator_flags.begin(), security_.coordinator_flags.end());
  args.insert(args.end(), coordinator_flags.begin(), coordinator_flags.end());
  coordinator_logs_.push_back(dir_ / "coordinator.log");
  coordinator_ = std::make_unique<Process>(TILECAST_COORDINATOR_BIN, args, coordinator_logs_[0]);
  // The coordinator writes the worker port first: once the client port is there, both are.
  address_ = absl::StrCat("127.0.0.1:", ReadPortFile(port_file));
  worker_address_ = security_.separate_worker_port
                        ? absl::StrCat("127.0.0.1:", ReadPortFile(worker_port_file))
                        : address_;
  // A restart binds the ports this run got, so that workers and clients find it again (the
  // indices are those of `args` above: --listen, --data-dir, --worker-listen values).
  coordinator_args_ = args;
  coordinator_args_[1] = address_;
  if (security_.separate_worker_port) coordinator_args_[7] = worker_address_;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      rpc::MakeChannel(address_, security_.stub);
  EXPECT_TRUE(channel.ok()) << channel.status();
  if (channel.ok()) stub_ = v1::RenderService::NewStub(*channel);
}

void Cluster::KillCoordinator() {
  coordinator_->Signal(SIGKILL);
  coordinator_->Wait(absl::Seconds(10));
}

bool Cluster::RestartCoordinator(bool fresh_data_dir) {
  if (coordinator_->running()) KillCoordinator();
  const fs::path port_file = dir_ / "coordinator.port";
  std::error_code ec;
  fs::remove(port_file, ec);
  fs::remove(dir_ / "coordinator.worker-port", ec);
  if (fresh_data_dir) coordinator_args_[5] = (dir_ / absl::StrCat("data", ++data_dirs_)).string();
  coordinator_logs_.push_back(dir_ /
                              absl::StrCat("coordinator-", coordinator_logs_.size(), ".log"));
  coordinator_ = std::make_unique<Process>(TILECAST_COORDINATOR_BIN, coordinator_args_,
                                           coordinator_logs_.back());
  return absl::StrCat("127.0.0.1:", ReadPortFile(port_file)) == address_;
}

Cluster::~Cluster() {
  workers_.clear();
  coordinator_.reset();
  std::error_code ec;
  if (!::testing::Test::HasFailure()) fs::remove_all(dir_, ec);
}

int Cluster::AddWorker(int threads, std::vector<std::string> flags) {
  const int index = int(workers_.size());
  std::vector<std::string> args{
      "--coordinator",       worker_address_,
      "--threads",           std::to_string(threads),
      "--reconnect-timeout", ScaledSeconds(10),
      "--cache-dir",         (dir_ / absl::StrCat("worker", index)).string()};
  args.insert(args.end(), security_.worker_flags.begin(), security_.worker_flags.end());
  args.insert(args.end(), flags.begin(), flags.end());
  workers_.push_back(std::make_unique<Process>(TILECAST_WORKER_BIN, args,
                                               dir_ / absl::StrCat("worker", index, ".log")));
  return index;
}

bool Cluster::WaitForWorkers(int n, absl::Duration timeout) {
  return WaitFor(
      [&] {
        auto w = ListWorkers();
        return w.ok() && w->workers_size() == n;
      },
      timeout);
}

absl::StatusOr<v1::JobStatus> Cluster::GetJob(const std::string& job_id) {
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(5)));
  v1::GetJobRequest request;
  request.set_job_id(job_id);
  v1::GetJobResponse response;
  grpc::Status s = stub_->GetJob(&context, request, &response);
  if (!s.ok()) return wire::FromGrpcStatus(s);
  return response.status();
}

absl::StatusOr<v1::ListWorkersResponse> Cluster::ListWorkers() {
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(5)));
  v1::ListWorkersResponse response;
  grpc::Status s = stub_->ListWorkers(&context, v1::ListWorkersRequest(), &response);
  if (!s.ok()) return wire::FromGrpcStatus(s);
  return response;
}

bool Cluster::WaitForFirstTile(const std::string& job_id, absl::Duration timeout) {
  return WaitFor(
      [&] {
        absl::StatusOr<v1::JobStatus> status = GetJob(job_id);
        return status.ok() && status->tiles_done() > 0;
      },
      timeout);
}

absl::StatusOr<v1::JobStatus> Cluster::WaitForJob(const std::string& job_id,
                                                  absl::Duration timeout) {
  absl::StatusOr<v1::JobStatus> last = absl::DeadlineExceededError("no status");
  WaitFor(
      [&] {
        last = GetJob(job_id);
        return last.ok() && last->state() >= v1::JOB_STATE_COMPLETED;
      },
      timeout);
  if (last.ok() && last->state() < v1::JOB_STATE_COMPLETED) {
    return absl::DeadlineExceededError(
        absl::StrCat(job_id, " still ", last->state(), " after ", absl::FormatDuration(timeout),
                     ": ", last->tiles_done(), "/", last->tiles_total(), " tiles"));
  }
  return last;
}

v1::CoordinatorStats Cluster::Stats() {
  absl::StatusOr<v1::ListWorkersResponse> response = ListWorkers();
  return response.ok() ? response->stats() : v1::CoordinatorStats();
}

v1::WorkerCounters Cluster::WorkerTotals() {
  v1::WorkerCounters total;
  absl::StatusOr<v1::ListWorkersResponse> response = ListWorkers();
  if (!response.ok()) return total;
  for (const v1::WorkerStatus& w : response->workers()) {
    const v1::WorkerCounters& c = w.counters();
    total.set_tiles_rendered(total.tiles_rendered() + c.tiles_rendered());
    total.set_tiles_cancelled(total.tiles_cancelled() + c.tiles_cancelled());
    total.set_scene_builds(total.scene_builds() + c.scene_builds());
    total.set_scene_cache_hits(total.scene_cache_hits() + c.scene_cache_hits());
    total.set_files_fetched(total.files_fetched() + c.files_fetched());
    total.set_bytes_fetched(total.bytes_fetched() + c.bytes_fetched());
  }
  return total;
}

std::optional<v1::WorkerStatus> Cluster::FindWorker(const std::string& name) {
  absl::StatusOr<v1::ListWorkersResponse> response = ListWorkers();
  if (!response.ok()) return std::nullopt;
  for (const v1::WorkerStatus& w : response->workers()) {
    if (w.name() == name) return w;
  }
  return std::nullopt;
}

int Cluster::RunCli(const std::vector<std::string>& args, std::string* output) {
  std::vector<std::string> with_address = args;
  with_address.insert(with_address.end(), {"--coordinator", address_});
  with_address.insert(with_address.end(), security_.cli_flags.begin(), security_.cli_flags.end());
  const fs::path log = dir_ / absl::StrCat("cli-", cli_runs_++, ".log");
  Process cli(ClientBinary(), with_address, log);
  const int code = cli.Wait(absl::Seconds(120)).value_or(-1);
  if (output != nullptr) *output = cli.log_text();
  return code;
}

std::string Cluster::Logs() const {
  std::string out;
  for (const fs::path& log : coordinator_logs_) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    out += absl::StrCat("--- ", log.filename().string(), "\n", ss.str());
  }
  for (size_t i = 0; i < workers_.size(); ++i) {
    out += absl::StrCat("--- worker ", i, "\n", workers_[i]->log_text());
  }
  return out.size() > 20000 ? out.substr(out.size() - 20000) : out;
}

absl::StatusOr<Image> RenderLocally(const fs::path& scene, int width, int height, int spp,
                                    int max_depth, int light_samples, uint32_t seed,
                                    RenderStats* stats) {
  RenderSettings settings;
  settings.width = width;
  settings.height = height;
  settings.spp = spp;
  settings.max_depth = max_depth;
  settings.light_samples = light_samples;
  settings.seed = seed;
  return RenderLocally(scene, settings, stats);
}

absl::StatusOr<Image> RenderLocally(const fs::path& scene, const RenderSettings& settings,
                                    RenderStats* stats) {
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(scene);
  if (!desc.ok()) return desc.status();
  if (absl::Status s = PrepareImageTextures(&*desc); !s.ok()) return s;
  auto built = BuildRenderScene(*desc);
  if (!built.ok()) return built.status();
  FrameOptions options;
  options.tile_size = 16;
  options.threads = 2;
  auto frame = RenderFrame(**built, settings, options);
  if (!frame.ok()) return frame.status();
  if (stats != nullptr) *stats = frame->stats;
  return std::move(frame->image);
}

std::string CompareBits(const Image& expected, const Image& actual) {
  if (expected.width != actual.width || expected.height != actual.height) {
    return absl::StrCat("size ", actual.width, "x", actual.height, " != ", expected.width, "x",
                        expected.height);
  }
  int64_t differing = 0;
  std::string first;
  for (size_t i = 0; i < expected.rgba.size(); ++i) {
    if (std::memcmp(&expected.rgba[i], &actual.rgba[i], sizeof(float)) != 0) {
      if (differing++ == 0) {
        const size_t pixel = i / 4;
        first = absl::StrCat("pixel (", pixel % size_t(expected.width), ",",
                             pixel / size_t(expected.width), ") channel ", i % 4, ": ",
                             actual.rgba[i], " != ", expected.rgba[i]);
      }
    }
  }
  if (differing == 0) return "";
  return absl::StrCat(differing, " floats differ; first at ", first);
}

fs::path WriteTestScene(const fs::path& dir) {
  fs::create_directories(dir / "meshes");
  std::ofstream(dir / "meshes" / "quad.obj") << "v -3 0 -3\nv 3 0 -3\nv 3 0 3\nv -3 0 3\n"
                                                "f 1 3 2\nf 1 4 3\n";
  std::ofstream(dir / "scene.json") << R"({
  "camera": {"eye": [0, 1.5, 6], "look_at": [0, 0.5, 0], "vfov_deg": 45},
  "image": {"width": 64, "height": 48},
  "render": {"spp": 2, "max_depth": 3},
  "background": [0.1, 0.1, 0.2],
  "materials": {
    "red": {"diffuse": [0.8, 0.2, 0.2], "specular": 0.5, "shininess": 64},
    "mirror": {"diffuse": 0.1, "reflectivity": 0.8},
    "floor": {"diffuse": 0.7}
  },
  "lights": [
    {"type": "point", "position": [2, 4, 3], "intensity": 20},
    {"type": "area", "corner": [-1, 3, -1], "edge_u": [2, 0, 0], "edge_v": [0, 0, 2],
     "intensity": 5, "samples": 4}
  ],
  "objects": [
    {"type": "sphere", "center": [-0.8, 0.7, 0], "radius": 0.7, "material": "red"},
    {"type": "sphere", "center": [0.9, 0.6, -0.5], "radius": 0.6, "material": "mirror"},
    {"type": "mesh", "file": "meshes/quad.obj", "material": "floor"}
  ]
})";
  return dir / "scene.json";
}

grpc::Status Upload(v1::RenderService::Stub& stub, const std::string& data, int64_t declared_size) {
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(10)));
  v1::UploadBlobResponse response;
  auto writer = stub.UploadBlob(&context, &response);
  v1::UploadBlobRequest chunk;
  chunk.set_digest(rpc::Sha256Hex(data));
  chunk.set_size_bytes(declared_size >= 0 ? declared_size : int64_t(data.size()));
  chunk.set_data(data);
  writer->Write(chunk);
  writer->WritesDone();
  return writer->Finish();
}

grpc::Status Submit(v1::RenderService::Stub& stub, const v1::SubmitJobRequest& request,
                    std::string* job_id) {
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(10)));
  v1::SubmitJobResponse response;
  const grpc::Status status = stub.SubmitJob(&context, request, &response);
  if (job_id != nullptr) *job_id = response.job_id();
  return status;
}

client::CallOptions Call(const Cluster& cluster) {
  client::CallOptions call;
  call.coordinator = cluster.address();
  call.security = cluster.security().stub;
  call.rpc_timeout = absl::Seconds(20);
  call.wait_timeout = absl::Seconds(90);
  return call;
}

void ExpectSameAsLocal(Cluster& cluster, const std::string& job_id,
                       const std::filesystem::path& scene) {
  auto status = cluster.GetJob(job_id);
  ASSERT_TRUE(status.ok()) << status.status();
  ASSERT_EQ(status->state(), v1::JOB_STATE_COMPLETED) << status->error() << cluster.Logs();
  const std::filesystem::path out = cluster.dir() / absl::StrCat(job_id, ".exr");
  ASSERT_TRUE(client::FetchImage(Call(cluster), job_id, out).ok());
  auto image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  // Every setting the job reports, the filter included.
  auto local = RenderLocally(scene, wire::FromProto(status->settings()));
  ASSERT_TRUE(local.ok()) << local.status();
  EXPECT_EQ(CompareBits(*local, *image), "") << job_id << " " << scene;
}

}  // namespace tilecast::testing
