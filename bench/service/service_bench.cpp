// Service overhead benchmark (a program, not a test): the same render through
//   (1) the core alone (RenderFrame + WriteImage, one process, T threads),
//   (2) the embedded default (client::EmbeddedService, as `tilecast render`: in-process
//       coordinator + one worker with T threads over gRPC in-process channels),
//   (3) a coordinator process with 2 worker processes (T/2 threads each),
// plus a tile-size sweep on (2) and the coordinator's dispatch rate with trivial 1-pixel tiles.
// Prints markdown (and writes it to --out).
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "client/client.h"
#include "client/embedded.h"
#include "common/rpc/channel.h"
#include "common/rpc/logging.h"
#include "common/wire/wire.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "worker/core/render.h"
#include "worker/image/image_io.h"
#include "worker/scene/scene_loader.h"

namespace {

namespace fs = std::filesystem;
using namespace tilecast;

struct Stats {
  std::vector<double> v;
  double median() const {
    auto s = v;
    std::sort(s.begin(), s.end());
    return s.empty()
               ? 0
               : (s.size() % 2 ? s[s.size() / 2] : (s[s.size() / 2 - 1] + s[s.size() / 2]) / 2);
  }
  double min() const { return v.empty() ? 0 : *std::min_element(v.begin(), v.end()); }
  double max() const { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }
};

struct Child {
  pid_t pid = -1;
  Child(const std::string& bin, std::vector<std::string> args, const fs::path& log) {
    args.insert(args.begin(), bin);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid = fork();
    if (pid == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      execv(bin.c_str(), argv.data());
      _exit(127);
    }
  }
  ~Child() {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
  }
};

// CPU seconds (user + system) of this process, and of child processes by pid.
double SelfCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         double(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}
double PidCpuSeconds(pid_t pid) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/stat"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t close = text.rfind(')');
  if (close == std::string::npos) return 0;
  std::vector<std::string> f = absl::StrSplit(text.substr(close + 2), ' ');
  if (f.size() < 13) return 0;
  return double(std::stoll(f[11]) + std::stoll(f[12])) / double(sysconf(_SC_CLK_TCK));
}

double ToSeconds(const google::protobuf::Timestamp& t) { return t.seconds() + t.nanos() * 1e-9; }

// Server-side job time (submit accepted -> COMPLETED, image encoded) and the dispatch time
// (first tile assigned -> COMPLETED).
struct JobTimes {
  double total = 0, running = 0;
  int64_t tiles = 0;
  uint64_t rays = 0;
};

absl::StatusOr<JobTimes> RunJob(client::CallOptions call, const client::JobRequest& request) {
  call.rpc_timeout = absl::Seconds(60);
  call.wait_timeout = absl::Seconds(600);
  auto job = client::Submit(call, request);
  if (!job.ok()) return job.status();
  // Follow the job by its (push) progress stream, not by polling: a poll loop would steal CPU
  // from the render it measures. Times come from the server-side timestamps.
  auto last = client::Watch(call, job->job_id, nullptr);
  if (!last.ok()) return last.status();
  auto stub = v1::RenderService::NewStub(
      call.channel != nullptr ? call.channel : *rpc::MakeChannel(call.coordinator, call.security));
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(10)));
  v1::GetJobRequest r;
  r.set_job_id(job->job_id);
  v1::GetJobResponse response;
  grpc::Status s = stub->GetJob(&context, r, &response);
  if (!s.ok()) return wire::FromGrpcStatus(s);
  const auto& st = response.status();
  if (st.state() == v1::JOB_STATE_COMPLETED) {
    JobTimes t;
    t.total = ToSeconds(st.end_time()) - ToSeconds(st.create_time());
    t.running = ToSeconds(st.end_time()) - ToSeconds(st.start_time());
    t.tiles = st.tiles_total();
    t.rays = st.rays().primary_rays() + st.rays().shadow_rays() + st.rays().secondary_rays();
    return t;
  }
  if (st.state() > v1::JOB_STATE_COMPLETED) return absl::AbortedError(st.error());
  return absl::DeadlineExceededError("job did not finish");
}

std::string ReadFirstLine(const std::string& cmd) {
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return "";
  char buf[512] = {};
  std::string s = fgets(buf, sizeof(buf), p) ? buf : "";
  pclose(p);
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string WaitPortFile(const fs::path& file) {
  for (int i = 0; i < 1000; ++i) {
    std::ifstream in(file);
    std::string port;
    if (in >> port) return port;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return "";
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene = std::string(TILECAST_SOURCE_DIR) + "/scenes/cornell_box.json";
  std::string size = "1920x1080", tiles_list = "8,16,32,64,128,256", out;
  int spp = 1, depth = 5, threads = 2, runs = 5, default_tile = 32, dispatch_size = 256;
  CLI::App app{"tilecast service overhead benchmark"};
  app.add_option("--scene", scene)->capture_default_str();
  app.add_option("--size", size)->capture_default_str();
  app.add_option("--spp", spp)->capture_default_str();
  app.add_option("--max-depth", depth)->capture_default_str();
  app.add_option("--threads", threads, "Total render threads")->capture_default_str();
  app.add_option("--runs", runs, "Timed runs per configuration (median reported)")
      ->capture_default_str();
  app.add_option("--tile", default_tile, "Tile size of the side-by-side comparison")
      ->capture_default_str();
  app.add_option("--sweep", tiles_list, "Tile sizes to sweep (embedded path)")
      ->capture_default_str();
  app.add_option("--dispatch-size", dispatch_size,
                 "Image edge for the 1-pixel-tile dispatch "
                 "test")
      ->capture_default_str();
  app.add_option("--out", out, "Also write the markdown here");
  CLI11_PARSE(app, argc, argv);
  rpc::SetupLogging("bench", "error");
  int width = 0, height = 0;
  std::sscanf(size.c_str(), "%dx%d", &width, &height);
  const fs::path tmp = fs::temp_directory_path() / absl::StrCat("tilecast-bench-", getpid());
  fs::create_directories(tmp);
  std::ostringstream md;
  const std::string load = ReadFirstLine("cat /proc/loadavg");
  md << "# Service overhead: core alone vs embedded vs coordinator + 2 worker processes\n\n"
     << "- Date: " << absl::FormatTime("%Y-%m-%dT%H:%MZ", absl::Now(), absl::UTCTimeZone()) << "\n"
     << "- Machine: " << ReadFirstLine("lscpu | sed -n 's/^Model name: *//p'") << ", "
     << std::thread::hardware_concurrency() << " cores; load average at start " << load << "\n"
     << "- Command: `" << absl::StrJoin(std::vector<std::string>(argv, argv + argc), " ") << "`\n"
     << absl::StrFormat(
            "- Scene %s at %dx%d, spp %d, max depth %d, %d threads in total, median of "
            "%d runs (after one warm-up run that uploads and builds the BVH).\n",
            fs::path(scene).filename().string(), width, height, spp, depth, threads, runs)
     << "- Times are wall seconds from submit to the encoded EXR (server-side timestamps); the "
        "core baseline is RenderFrame + WriteImage(EXR) in one process.\n\n";

  // All three paths stay up for the whole run and are measured in interleaved rounds (the
  // order rotates every round), so a change in machine load hits them alike; the ratios are
  // the medians of the per-round ratios.
  auto desc = LoadSceneFile(scene);
  if (!desc.ok()) {
    std::cerr << desc.status() << "\n";
    return 1;
  }
  auto built = BuildRenderScene(*desc);
  if (!built.ok()) return 1;
  RenderSettings settings;
  settings.width = width;
  settings.height = height;
  settings.spp = spp;
  settings.max_depth = depth;
  uint64_t core_rays = 0;
  double core_render_last = 0;
  auto run_core = [&](int tile) {
    FrameOptions fo;
    fo.tile_size = tile;
    fo.threads = threads;
    const absl::Time t0 = absl::Now();
    auto frame = RenderFrame(**built, settings, fo);
    const absl::Time t1 = absl::Now();
    (void)WriteImage(frame->image, tmp / "core.exr");
    core_rays = frame->stats.total_rays();
    core_render_last = absl::ToDoubleSeconds(t1 - t0);
    return absl::ToDoubleSeconds(absl::Now() - t0);
  };

  client::JobRequest request;
  request.scene = scene;
  request.width = width;
  request.height = height;
  request.spp = spp;
  request.max_depth = depth;
  request.format = "exr";

  // The embedded default exactly as `tilecast render` runs it.
  auto embedded = client::EmbeddedService::Start(threads, tmp / "embedded");
  if (!embedded.ok()) {
    std::cerr << embedded.status() << "\n";
    return 1;
  }
  const client::CallOptions embedded_call = (*embedded)->call();

  const fs::path port_file = tmp / "port";
  auto coordinator = std::make_unique<Child>(
      TILECAST_COORDINATOR_BIN,
      std::vector<std::string>{"--listen", "127.0.0.1:0", "--port-file", port_file.string(),
                               "--data-dir", (tmp / "dist").string(), "--log-level", "warn",
                               "--insecure-plaintext", "--no-auth"},
      tmp / "coordinator.log");
  client::CallOptions dist_call;
  dist_call.coordinator = "127.0.0.1:" + WaitPortFile(port_file);
  dist_call.security = rpc::ClientSecurity::Plaintext();  // Loopback, as measured before.
  const std::string& dist_address = dist_call.coordinator;
  const std::string per_worker = std::to_string(std::max(1, threads / 2));
  std::vector<std::unique_ptr<Child>> workers;
  for (int i = 0; i < 2; ++i) {
    workers.push_back(std::make_unique<Child>(
        TILECAST_WORKER_BIN,
        std::vector<std::string>{"--coordinator", dist_address, "--insecure-plaintext", "--threads",
                                 per_worker, "--log-level", "warn", "--cache-dir",
                                 (tmp / absl::StrCat("cache", i)).string()},
        tmp / absl::StrCat("w", i, ".log")));
  }
  auto run_job = [&](const client::CallOptions& call, int tile, double* running) {
    client::JobRequest r = request;
    r.tile_size = tile;
    auto t = RunJob(call, r);
    if (!t.ok()) {
      std::cerr << t.status() << "\n";
      std::exit(1);
    }
    if (running) *running = t->running;
    return t->total;
  };
  // Warm-up: uploads, scene builds on every worker, first-touch of memory.
  run_core(default_tile);
  run_job(embedded_call, default_tile, nullptr);
  for (int i = 0; i < 2; ++i) run_job(dist_call, default_tile, nullptr);

  Stats core_render, core_total, emb_total, dist_total, emb_ratio, dist_ratio;
  Stats cpu[3];
  auto dist_cpu = [&] {
    double c = PidCpuSeconds(coordinator->pid);
    for (auto& w : workers) c += PidCpuSeconds(w->pid);
    return c;
  };
  for (int r = 0; r < runs; ++r) {
    double times[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      const int which = (k + r) % 3;
      const double c0 = which == 2 ? dist_cpu() : SelfCpuSeconds();
      if (which == 0) times[0] = run_core(default_tile);
      if (which == 1) times[1] = run_job(embedded_call, default_tile, nullptr);
      if (which == 2) times[2] = run_job(dist_call, default_tile, nullptr);
      cpu[which].v.push_back((which == 2 ? dist_cpu() : SelfCpuSeconds()) - c0);
      if (which == 0) core_render.v.push_back(core_render_last);
    }
    core_total.v.push_back(times[0]);
    emb_total.v.push_back(times[1]);
    dist_total.v.push_back(times[2]);
    emb_ratio.v.push_back(times[1] / times[0]);
    dist_ratio.v.push_back(times[2] / times[0]);
    std::cerr << absl::StrFormat("round %d: core %.3f embedded %.3f distributed %.3f\n", r,
                                 times[0], times[1], times[2]);
  }

  // Tile sweep on the embedded path, interleaved with the core at the same tile size.
  std::vector<int> sweep_tiles;
  for (const auto& part : absl::StrSplit(tiles_list, ',')) {
    sweep_tiles.push_back(std::stoi(std::string(part)));
  }
  std::vector<Stats> sweep(sweep_tiles.size()), sweep_ratio(sweep_tiles.size());
  const int sweep_runs = std::max(3, runs / 2 + 1);
  for (int r = 0; r < sweep_runs; ++r) {
    for (size_t k = 0; k < sweep_tiles.size(); ++k) {
      const size_t i = (k + size_t(r)) % sweep_tiles.size();
      const double c = run_core(sweep_tiles[i]);
      const double e = run_job(embedded_call, sweep_tiles[i], nullptr);
      sweep[i].v.push_back(e);
      sweep_ratio[i].v.push_back(e / c);
      std::cerr << absl::StrFormat("sweep tile %d: core %.3f embedded %.3f\n", sweep_tiles[i], c,
                                   e);
    }
  }

  // Dispatch rate with trivial tiles.
  double dispatch_embedded = 0, dispatch_distributed = 0;
  int64_t dispatch_tiles = 0;
  const fs::path empty_scene = tmp / "empty.json";
  std::ofstream(empty_scene) << R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]},
                                    "background": [0.2, 0.3, 0.4]})";
  client::JobRequest trivial;
  trivial.scene = empty_scene;
  trivial.width = dispatch_size;
  trivial.height = dispatch_size;
  trivial.spp = 1;
  trivial.max_depth = 0;
  trivial.tile_size = 1;
  trivial.format = "exr";
  for (int i = 0; i < 3; ++i) {
    auto d = RunJob(dist_call, trivial);
    auto e = RunJob(embedded_call, trivial);
    if (!d.ok() || !e.ok()) return 1;
    dispatch_tiles = d->tiles;
    dispatch_distributed = std::max(dispatch_distributed, double(d->tiles) / d->running);
    dispatch_embedded = std::max(dispatch_embedded, double(e->tiles) / e->running);
  }
  embedded->reset();
  workers.clear();
  coordinator.reset();

  auto row = [&](const char* name, const Stats& s, const std::string& ratio) {
    md << absl::StrFormat("| %s | %.3f | %.3f | %.3f | %s | %.2f |\n", name, s.median(), s.min(),
                          s.max(), ratio, double(core_rays) / s.median() * 1e-6);
  };
  md << "## Side by side (tile " << default_tile << ")\n\n"
     << "| path | median s | min s | max s | median of per-round ratios to core+encode | "
        "Mrays/s (median) |\n|---|---|---|---|---|---|\n";
  row("core RenderFrame only", core_render, "–");
  row("core RenderFrame + WriteImage(EXR)", core_total, "**1 (baseline)**");
  row("embedded (`tilecast render` path)", emb_total,
      absl::StrFormat("**%.3f**", emb_ratio.median()));
  row("coordinator + 2 worker processes", dist_total,
      absl::StrFormat("**%.3f**", dist_ratio.median()));
  md << absl::StrFormat(
      "\nOverhead at the default tile: embedded **%+.1f%%**, distributed **%+.1f%%** (goal: "
      "within 5%%). Per-round ratios, embedded: %s; distributed: %s.\n\n",
      (emb_ratio.median() - 1) * 100, (dist_ratio.median() - 1) * 100,
      absl::StrJoin(emb_ratio.v, ", ",
                    [](std::string* o, double v) { absl::StrAppendFormat(o, "%.3f", v); }),
      absl::StrJoin(dist_ratio.v, ", ",
                    [](std::string* o, double v) { absl::StrAppendFormat(o, "%.3f", v); }));
  md << absl::StrFormat(
      "CPU seconds per render (user + system, all processes of the path; median): core %.3f, "
      "embedded %.3f (%+.1f%%), distributed %.3f (%+.1f%%).\n\n",
      cpu[0].median(), cpu[1].median(), (cpu[1].median() / cpu[0].median() - 1) * 100,
      cpu[2].median(), (cpu[2].median() / cpu[0].median() - 1) * 100);
  md << "## Tile-size sweep (embedded path vs the core at the same tile size)\n\n| tile | tiles | "
        "embedded median s | min s | max s | median ratio to core+encode "
        "|\n|---|---|---|---|---|---|\n";
  for (size_t i = 0; i < sweep_tiles.size(); ++i) {
    const int tile = sweep_tiles[i];
    const int64_t n = int64_t((width + tile - 1) / tile) * ((height + tile - 1) / tile);
    md << absl::StrFormat("| %d | %d | %.3f | %.3f | %.3f | %.3f |\n", tile, n, sweep[i].median(),
                          sweep[i].min(), sweep[i].max(), sweep_ratio[i].median());
  }
  md << absl::StrFormat(
      "\n## Dispatch rate (1-pixel tiles, empty scene, %dx%d = %d tiles)\n\n"
      "| path | tiles/s (best of 3, first assignment -> completed) |\n|---|---|\n"
      "| embedded, 1 worker x %d threads | %.0f |\n| coordinator + 2 worker processes | %.0f |\n",
      dispatch_size, dispatch_size, dispatch_tiles, threads, dispatch_embedded,
      dispatch_distributed);
  std::cout << md.str();
  if (!out.empty()) std::ofstream(out) << md.str();
  std::error_code ec;
  fs::remove_all(tmp, ec);
  return 0;
}
