// Restart faults (issue 11): the coordinator is SIGKILLed and started again with the same
// --listen and --data-dir while jobs run, clients wait and workers render. Real processes on
// 127.0.0.1 (tests/integration/harness.h); every wait is bounded in count and time.
//
// The tests marked NEEDS THE JOB STORE fail until the coordinator keeps its jobs in --data-dir:
// a coordinator without it comes back with no jobs, so the job they follow is gone.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "client/client.h"
#include "common/rpc/channel.h"
#include "tests/integration/harness.h"
#include "worker/image/image_io.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

// Long enough on two shared cores (about 7 render-thread seconds) that three kills land
// mid-job; the image is small enough to render again locally as the reference.
constexpr int kWidth = 384, kHeight = 288, kTile = 16;
// 128 samples, fewer by the factor TILECAST_TEST_TIMEOUT_SCALE stretches the waits: the
// ThreadSanitizer tier renders about ten times slower (69 render-thread seconds for this job),
// and the job, plus the local reference after it, outlasted the CLI's wait beside another
// restart test. A third of the samples still lasts long enough for the kills.
int Spp() {
  static const int spp = std::max(
      16, int(std::lround(128.0 / absl::ToDoubleSeconds(ScaledTimeout(absl::Seconds(1))))));
  return spp;
}
constexpr int kTiles = (kWidth / kTile) * (kHeight / kTile);
// Each worker may hold at most this many tiles: what a kill can make it render twice.
constexpr int kMaxInFlight = 4;

// Seeded from TILECAST_FAULT_SEED, else the clock; printed so that a failure can be replayed.
uint32_t FaultSeed() {
  const char* env = std::getenv("TILECAST_FAULT_SEED");
  const uint32_t seed = env != nullptr ? uint32_t(std::strtoul(env, nullptr, 10))
                                       : uint32_t(absl::ToUnixMicros(absl::Now()));
  std::cout << "fault seed: " << seed << " (TILECAST_FAULT_SEED=" << seed << " replays it)\n";
  ::testing::Test::RecordProperty("fault_seed", std::to_string(seed));
  return seed;
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The tilecast CLI as a process that runs while the test kills and restarts the coordinator.
std::unique_ptr<Process> StartCli(Cluster& cluster, std::vector<std::string> args,
                                  const std::string& name) {
  args.insert(args.end(), {"--coordinator", cluster.address()});
  const auto& flags = cluster.security().cli_flags;
  args.insert(args.end(), flags.begin(), flags.end());
  return std::make_unique<Process>(ClientBinary(), args, cluster.dir() / (name + ".log"));
}

std::vector<std::string> JobArgs(const fs::path& scene, const fs::path& out) {
  return {"submit", scene.string(),
          "-o",     out.string(),
          "--size", absl::StrCat(kWidth, "x", kHeight),
          "--spp",  std::to_string(Spp()),
          "--tile", std::to_string(kTile)};
}

client::JobRequest JobRequestFor(const fs::path& scene) {
  client::JobRequest request;
  request.scene = scene;
  request.width = kWidth;
  request.height = kHeight;
  request.spp = Spp();
  request.tile_size = kTile;
  return request;
}

absl::StatusOr<std::vector<std::string>> JobIds(Cluster& cluster) {
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(5)));
  v1::ListJobsResponse response;
  grpc::Status s = cluster.stub().ListJobs(&context, v1::ListJobsRequest(), &response);
  if (!s.ok()) return absl::UnavailableError(s.error_message());
  std::vector<std::string> ids;
  for (const v1::JobStatus& job : response.jobs()) ids.push_back(job.job_id());
  return ids;
}

// A TCP port on 127.0.0.1 that nothing listens on (bound, then closed again).
int UnusedPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  close(fd);
  return ntohs(addr.sin_port);
}

// Compares the image a client wrote with the local render of the job's settings.
void ExpectFileSameAsLocal(const fs::path& file, const fs::path& scene) {
  absl::StatusOr<Image> image = ReadImage(file);
  ASSERT_TRUE(image.ok()) << image.status();
  absl::StatusOr<Image> local = RenderLocally(scene, kWidth, kHeight, Spp(), /*max_depth=*/3);
  ASSERT_TRUE(local.ok()) << local.status();
  EXPECT_EQ(CompareBits(*local, *image), "") << file;
}

// NEEDS THE JOB STORE. Three SIGKILLs at seeded random moments of one running job, each
// followed by a restart: the job completes, bit-identical to the local render, and the tiles
// rendered twice (workers' tiles_rendered summed, minus the job's tiles) are at most what the
// workers could hold at the kills.
TEST(RestartFaultsTest, AJobSurvivesThreeCoordinatorKills) {
  std::mt19937 random(FaultSeed());
  // No speculative copies: every tile rendered twice is then the kills' doing.
  Cluster cluster({"--no-duplicates"});
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  for (int i = 0; i < 2; ++i) {
    cluster.AddWorker(1, {"--max-in-flight", std::to_string(kMaxInFlight)});
  }
  ASSERT_TRUE(cluster.WaitForWorkers(2)) << cluster.Logs();
  absl::StatusOr<client::Submitted> job = client::Submit(Call(cluster), JobRequestFor(scene));
  ASSERT_TRUE(job.ok()) << job.status();

  constexpr int kKills = 3;
  int64_t held_at_kills = 0;  // What the coordinator had leased out just before each kill.
  int64_t done_before = 0;
  for (int kill = 0; kill < kKills; ++kill) {
    // A moment while the job runs: some progress since the last restart, then a random delay.
    absl::StatusOr<v1::JobStatus> progress;
    ASSERT_TRUE(WaitFor(
        [&] {
          progress = cluster.GetJob(job->job_id);
          // NOT_FOUND: the restarted coordinator has forgotten the job; no point waiting.
          return (progress.ok() && progress->tiles_done() > done_before) ||
                 progress.status().code() == absl::StatusCode::kNotFound;
        },
        absl::Seconds(20)))
        << "kill " << kill << ": " << job->job_id << " makes no progress\n"
        << cluster.Logs();
    ASSERT_TRUE(progress.ok()) << "after kill " << kill - 1 << ": " << progress.status()
                               << " (a coordinator without the job store forgets its jobs)";
    const int delay_ms = std::uniform_int_distribution<int>(100, 700)(random);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    absl::StatusOr<v1::JobStatus> st = cluster.GetJob(job->job_id);
    ASSERT_TRUE(st.ok()) << st.status();
    if (st->state() >= v1::JOB_STATE_COMPLETED) break;  // A fast machine: fewer kills.
    done_before = st->tiles_done();
    if (absl::StatusOr<v1::ListWorkersResponse> w = cluster.ListWorkers(); w.ok()) {
      for (const v1::WorkerStatus& s : w->workers()) held_at_kills += s.tiles_in_flight();
    }
    std::cout << "kill " << kill << " after " << delay_ms << " ms at " << done_before << "/"
              << kTiles << " tiles\n";
    cluster.KillCoordinator();
    ASSERT_TRUE(cluster.RestartCoordinator()) << cluster.Logs();
    const absl::Time restarted = absl::Now();
    ASSERT_TRUE(cluster.WaitForWorkers(2, absl::Seconds(15))) << cluster.Logs();
    std::cout << "workers back " << absl::FormatDuration(absl::Now() - restarted)
              << " after the restart\n";
  }
  absl::StatusOr<v1::JobStatus> end = cluster.WaitForJob(job->job_id, absl::Seconds(45));
  ASSERT_TRUE(end.ok()) << end.status() << cluster.Logs();
  ASSERT_EQ(end->state(), v1::JOB_STATE_COMPLETED) << end->error();
  ExpectSameAsLocal(cluster, job->job_id, scene);

  // Heartbeats carry the counters: wait until they cover the whole job, then one beat more.
  ASSERT_TRUE(
      WaitFor([&] { return cluster.WorkerTotals().tiles_rendered() >= kTiles; }, absl::Seconds(10)))
      << cluster.Logs();
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const int64_t twice = cluster.WorkerTotals().tiles_rendered() - kTiles;
  std::cout << "tiles rendered twice: " << twice << " of " << kTiles
            << " (leased at the kills: " << held_at_kills << ")\n";
  RecordProperty("tiles_rendered_twice", std::to_string(twice));
  EXPECT_GE(twice, 0);
  // A worker never holds more than --max-in-flight tiles, so no kill costs more than that.
  EXPECT_LE(twice, int64_t(kKills) * 2 * kMaxInFlight);
}

// NEEDS THE JOB STORE. `tilecast submit` (waiting, the default) started before the kill rides
// through it and writes the image; a job submitted after the restart has an id never seen
// before it.
TEST(RestartFaultsTest, SubmitAndWaitRidesThroughAKillAndRestart) {
  std::mt19937 random(FaultSeed());
  Cluster cluster({"--no-duplicates"});
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2)) << cluster.Logs();
  const fs::path out = cluster.dir() / "out.exr";
  std::vector<std::string> args = JobArgs(scene, out);
  args.insert(args.end(), {"--timeout", ScaledSeconds(50), "--retry-timeout", ScaledSeconds(20)});
  std::unique_ptr<Process> cli = StartCli(cluster, args, "submit");

  std::string job_id;
  ASSERT_TRUE(WaitFor(
      [&] {
        absl::StatusOr<std::vector<std::string>> ids = JobIds(cluster);
        if (!ids.ok() || ids->empty()) return false;
        job_id = ids->front();
        absl::StatusOr<v1::JobStatus> st = cluster.GetJob(job_id);
        return st.ok() && st->tiles_done() > 0;
      },
      absl::Seconds(20)))
      << cli->log_text() << cluster.Logs();
  std::this_thread::sleep_for(
      std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 500)(random)));
  cluster.KillCoordinator();
  // Down for a moment, so that the client sees connections refused, not just a broken stream.
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  ASSERT_TRUE(cluster.RestartCoordinator()) << cluster.Logs();

  const std::optional<int> code = cli->Wait(ScaledTimeout(absl::Seconds(55)));
  const std::string said = cli->log_text();
  ASSERT_EQ(code, 0) << said << cluster.Logs();
  EXPECT_TRUE(absl::StrContains(said, "retrying in")) << said;
  EXPECT_TRUE(fs::exists(out)) << said;
  EXPECT_FALSE(fs::exists(out.string() + ".part"));
  ExpectFileSameAsLocal(out, scene);

  client::JobRequest again = JobRequestFor(scene);
  again.spp = 1;
  absl::StatusOr<client::Submitted> later = client::Submit(Call(cluster), again);
  ASSERT_TRUE(later.ok()) << later.status();
  EXPECT_NE(later->job_id, job_id);
}

// Job ids are never reused across a restart: three jobs before, three after, all distinct.
// (Queued jobs; no worker is needed.)
TEST(RestartFaultsTest, JobIdsAfterARestartAreNew) {
  Cluster cluster;
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  std::set<std::string> before;
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<client::Submitted> job = client::Submit(Call(cluster), JobRequestFor(scene));
    ASSERT_TRUE(job.ok()) << job.status();
    before.insert(job->job_id);
  }
  ASSERT_EQ(before.size(), 3u);
  cluster.KillCoordinator();
  ASSERT_TRUE(cluster.RestartCoordinator()) << cluster.Logs();
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<client::Submitted> job = client::Submit(Call(cluster), JobRequestFor(scene));
    ASSERT_TRUE(job.ok()) << job.status();
    EXPECT_FALSE(before.contains(job->job_id)) << job->job_id << " was issued before the restart";
    before.insert(job->job_id);
  }
}

// A coordinator that is down when `tilecast submit` starts and comes back a few seconds later:
// the CLI says it is retrying, then submits, waits and writes the image.
TEST(RestartFaultsTest, SubmitRidesThroughACoordinatorThatIsDownBeforeTheSubmission) {
  Cluster cluster;
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  cluster.KillCoordinator();
  const fs::path out = cluster.dir() / "out.png";
  std::unique_ptr<Process> cli =
      StartCli(cluster,
               {"submit", scene.string(), "-o", out.string(), "--timeout", ScaledSeconds(50),
                "--retry-timeout", ScaledSeconds(30)},
               "submit");
  ASSERT_TRUE(
      WaitFor([&] { return absl::StrContains(cli->log_text(), "retrying in"); }, absl::Seconds(10)))
      << cli->log_text();
  std::this_thread::sleep_for(std::chrono::seconds(2));
  EXPECT_TRUE(cli->running()) << cli->log_text();
  ASSERT_TRUE(cluster.RestartCoordinator()) << cluster.Logs();

  const std::optional<int> code = cli->Wait(ScaledTimeout(absl::Seconds(45)));
  const std::string said = cli->log_text();
  ASSERT_EQ(code, 0) << said << cluster.Logs();
  // The line a user sees names the coordinator and the wait.
  EXPECT_TRUE(absl::StrContains(
      said, "tilecast: coordinator unavailable (coordinator " + cluster.address() + " unreachable"))
      << said;
  EXPECT_TRUE(fs::exists(out)) << said;
  EXPECT_FALSE(fs::exists(out.string() + ".part"));
  absl::StatusOr<Image> image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width, 64);
  EXPECT_EQ(image->height, 48);
}

// When the budget runs out the CLI exits 1 naming the coordinator and the last status; with
// --retry-timeout 0 it does not retry at all.
TEST(RestartFaultsTest, GivingUpNamesTheCoordinatorAndTheLastStatus) {
  const fs::path dir = MakeTempDir("faults-giveup");
  const fs::path scene = WriteTestScene(dir / "scene");
  const std::string address = absl::StrCat("127.0.0.1:", UnusedPort());
  const auto run = [&](const std::string& retry_timeout, std::string* said) {
    Process cli(ClientBinary(),
                {"submit", scene.string(), "-o", (dir / "out.png").string(), "--coordinator",
                 address, "--insecure-plaintext", "--retry-timeout", retry_timeout},
                dir / absl::StrCat("cli-", retry_timeout, ".log"));
    const absl::Time start = absl::Now();
    const std::optional<int> code = cli.Wait(ScaledTimeout(absl::Seconds(20)));
    *said = cli.log_text();
    return std::make_pair(code, absl::Now() - start);
  };
  std::string said;
  auto [code, took] = run("2", &said);
  EXPECT_EQ(code, 1) << said;
  // The back-offs are 0.1, 0.2, 0.4, 0.8, 1.6 s nominal, each drawn from half to all of it, and
  // the CLI stops once the next one would end past the 2 s budget: the first four always fit
  // (at most 1.5 s), so it waits at least 0.05 + 0.1 + 0.2 + 0.4 = 0.75 s before giving up. (A
  // bound of 1 s failed when the draws were short: 4 retries over 0.9 s, then a fifth past 2 s.)
  EXPECT_GE(took, absl::Milliseconds(750)) << said;
  EXPECT_LT(took, absl::Seconds(15)) << said;
  EXPECT_TRUE(absl::StrContains(said, "retrying in")) << said;
  EXPECT_TRUE(absl::StrContains(said, "tilecast: coordinator " + address + " unreachable")) << said;
  EXPECT_TRUE(absl::StrContains(said, "gave up after")) << said;
  EXPECT_FALSE(fs::exists(dir / "out.png"));

  std::tie(code, took) = run("0", &said);
  EXPECT_EQ(code, 1) << said;
  EXPECT_FALSE(absl::StrContains(said, "retrying in")) << said;
  EXPECT_TRUE(absl::StrContains(said, address)) << said;
  std::error_code ec;
  if (!HasFailure()) fs::remove_all(dir, ec);
}

// A draining coordinator answers UNAVAILABLE with the DRAINING reason: the CLI fails at once
// with its message instead of spinning on it for its whole drain.
TEST(RestartFaultsTest, ADrainingCoordinatorFailsTheSubmissionAtOnce) {
  Cluster cluster;  // No worker: the queued job keeps the coordinator draining.
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  absl::StatusOr<client::Submitted> job = client::Submit(Call(cluster), JobRequestFor(scene));
  ASSERT_TRUE(job.ok()) << job.status();
  cluster.coordinator().Signal(SIGTERM);
  ASSERT_TRUE(WaitFor([&] { return cluster.Stats().draining(); }, absl::Seconds(10)))
      << cluster.Logs();
  const absl::Time start = absl::Now();
  std::string said;
  const int code = cluster.RunCli({"submit", scene.string(), "-o",
                                   (cluster.dir() / "out.png").string(), "--retry-timeout", "30"},
                                  &said);
  EXPECT_EQ(code, 1) << said;
  EXPECT_LT(absl::Now() - start, absl::Seconds(10)) << said;
  EXPECT_TRUE(absl::StrContains(said, "draining")) << said;
  EXPECT_FALSE(absl::StrContains(said, "retrying in")) << said;
}

// `tilecast watch` of a job the restarted coordinator does not have (here: a fresh --data-dir,
// so this holds with or without the job store) fails with a clear message instead of
// retrying NOT_FOUND until its timeout.
TEST(RestartFaultsTest, WatchOfAJobGoneAfterARestartFailsClearly) {
  Cluster cluster;  // No worker: the job stays queued while watched.
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  absl::StatusOr<client::Submitted> job = client::Submit(Call(cluster), JobRequestFor(scene));
  ASSERT_TRUE(job.ok()) << job.status();
  std::unique_ptr<Process> cli = StartCli(
      cluster,
      {"watch", job->job_id, "--timeout", ScaledSeconds(50), "--retry-timeout", ScaledSeconds(20)},
      "watch");
  std::this_thread::sleep_for(std::chrono::seconds(1));  // The stream is open.
  ASSERT_TRUE(cli->running()) << cli->log_text();
  cluster.KillCoordinator();
  ASSERT_TRUE(cluster.RestartCoordinator(/*fresh_data_dir=*/true)) << cluster.Logs();
  const std::optional<int> code = cli->Wait(ScaledTimeout(absl::Seconds(25)));
  const std::string said = cli->log_text();
  EXPECT_EQ(code, 1) << said;
  EXPECT_TRUE(absl::StrContains(said, absl::StrCat("job ", job->job_id, " is gone: coordinator ",
                                                   cluster.address(), " came back without it")))
      << said;
}

// FetchImage from an offset returns the rest of the file with the total size in the first
// message; an offset outside 0..size is OUT_OF_RANGE naming `offset`. The CLI's fetch leaves
// no partial file behind when it fails.
TEST(RestartFaultsTest, FetchImageResumesAtAnOffset) {
  Cluster cluster;
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  client::JobRequest request;
  request.scene = scene;
  absl::StatusOr<client::Submitted> job = client::Submit(Call(cluster), request);
  ASSERT_TRUE(job.ok()) << job.status();
  absl::StatusOr<v1::JobStatus> end = cluster.WaitForJob(job->job_id);
  ASSERT_TRUE(end.ok() && end->state() == v1::JOB_STATE_COMPLETED) << cluster.Logs();

  struct Fetched {
    grpc::Status status;
    int messages = 0;
    int64_t size_bytes = -1;
    v1::ImageFormat format = v1::IMAGE_FORMAT_UNSPECIFIED;
    std::string data;
  };
  const auto fetch = [&](int64_t offset) {
    grpc::ClientContext context;
    context.set_deadline(rpc::DeadlineAfter(absl::Seconds(10)));
    v1::FetchImageRequest r;
    r.set_job_id(job->job_id);
    r.set_offset(offset);
    auto reader = cluster.stub().FetchImage(&context, r);
    Fetched f;
    v1::FetchImageResponse chunk;
    while (reader->Read(&chunk)) {
      if (f.messages++ == 0) {
        f.size_bytes = chunk.size_bytes();
        f.format = chunk.format();
      }
      f.data += chunk.data();
    }
    f.status = reader->Finish();
    return f;
  };
  const Fetched whole = fetch(0);
  ASSERT_TRUE(whole.status.ok()) << whole.status.error_message();
  const int64_t size = int64_t(whole.data.size());
  ASSERT_GT(size, 2);
  EXPECT_EQ(whole.size_bytes, size);

  const Fetched rest = fetch(size / 2);
  ASSERT_TRUE(rest.status.ok()) << rest.status.error_message();
  EXPECT_EQ(rest.size_bytes, size);  // The total, whatever the offset.
  EXPECT_EQ(rest.format, whole.format);
  EXPECT_EQ(rest.data, whole.data.substr(size_t(size / 2)));

  const Fetched none = fetch(size);  // Nothing left: one message with the size and format.
  ASSERT_TRUE(none.status.ok()) << none.status.error_message();
  EXPECT_EQ(none.messages, 1);
  EXPECT_EQ(none.size_bytes, size);
  EXPECT_TRUE(none.data.empty());

  for (int64_t bad : {size + 1, int64_t(-1)}) {
    const Fetched f = fetch(bad);
    EXPECT_EQ(f.status.error_code(), grpc::StatusCode::OUT_OF_RANGE) << bad;
    EXPECT_TRUE(absl::StrContains(f.status.error_message(), "offset")) << f.status.error_message();
    EXPECT_TRUE(f.data.empty());
  }

  // The CLI: the image under its name, nothing beside it; an unknown job leaves no file.
  const fs::path out = cluster.dir() / "fetched.exr";
  std::string said;
  ASSERT_EQ(cluster.RunCli({"fetch", job->job_id, "-o", out.string()}, &said), 0) << said;
  EXPECT_EQ(ReadFile(out), whole.data);
  EXPECT_FALSE(fs::exists(out.string() + ".part"));
  const fs::path missing = cluster.dir() / "missing.png";
  EXPECT_EQ(cluster.RunCli(
                {"fetch", "job-00000000000000000000000000000000", "-o", missing.string()}, &said),
            1)
      << said;
  EXPECT_FALSE(fs::exists(missing));
  EXPECT_FALSE(fs::exists(missing.string() + ".part"));
}

}  // namespace
}  // namespace tilecast::testing
