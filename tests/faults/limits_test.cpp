// The coordinator's memory stays bounded by design (issue 11): a huge job queued behind others
// costs it almost nothing, a job over the memory budget is refused with the budget named, and a
// long stream of small jobs (the soak) leaves its memory where it started while ListJobs pages
// stay fast. Real processes on 127.0.0.1; every loop bounded in count and time.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "tests/integration/harness.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

constexpr int64_t kMiB = int64_t(1) << 20;

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

// Resident memory of a process, from /proc (VmRSS, in kB).
int64_t RssBytes(pid_t pid) {
  std::ifstream status(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atoll(line.c_str() + 6) * 1024;
  }
  return -1;
}

client::JobRequest Job(const fs::path& scene, int width, int height, int tile) {
  client::JobRequest job;
  job.scene = scene;
  job.width = width;
  job.height = height;
  job.spp = 1;
  job.max_depth = 1;
  job.tile_size = tile;
  job.format = "png";
  return job;
}

TEST(MemoryBound, AHugeJobQueuedBehindOthersCostsTheCoordinatorOnlyItsBookkeeping) {
  Cluster cluster;  // No worker: every job stays QUEUED.
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const client::CallOptions call = Call(cluster);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(client::Submit(call, Job(scene, 1920, 1080, 32)).ok());
  absl::SleepFor(absl::Milliseconds(200));
  const int64_t before = RssBytes(cluster.coordinator().pid());
  absl::StatusOr<client::Submitted> huge = client::Submit(call, Job(scene, 16384, 16384, 32));
  ASSERT_TRUE(huge.ok()) << huge.status();
  absl::SleepFor(absl::Milliseconds(200));
  const int64_t after = RssBytes(cluster.coordinator().pid());
  const absl::StatusOr<v1::JobStatus> status = cluster.GetJob(huge->job_id);
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(status->queue_position(), 3);
  // A float framebuffer of 16384 x 16384 would be 4 GiB. What the job holds instead: 262144
  // tiles of scheduler state and one 32-row band reserved for its assembly, 21 MiB of budget,
  // of which only the scheduler state (about 7 MiB) is touched while it waits.
  const int64_t reserved = cluster.Stats().memory_reserved_bytes();
  std::cout << "coordinator RSS before " << before / kMiB << " MiB, after queueing 16384x16384 "
            << after / kMiB << " MiB (+" << (after - before) / kMiB << " MiB); budget reserved "
            << reserved / kMiB << " MiB\n";
  EXPECT_LT(after - before, 32 * kMiB);
  EXPECT_LT(reserved, 32 * kMiB);
}

TEST(MemoryBound, AJobOverTheMemoryBudgetIsRefusedWithTheBudgetNamedAndLeavesNothing) {
  Cluster cluster({"--memory-budget-mb", "16"});
  cluster.AddWorker();
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  std::string output;
  const int code = cluster.RunCli({"submit", scene.string(), "--size", "16384x16384", "--tile",
                                   "32", "--detach", "-o", (cluster.dir() / "huge.png").string()},
                                  &output);
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("tilecast: memory: the job needs 21 MiB of coordinator memory (262144 "
                        "tiles, 16384-pixel bands), more than the whole memory budget of 16 MiB "
                        "(--memory-budget-mb); use larger tiles or a larger budget"),
            std::string::npos)
      << output;
  // No phantom job, in memory or (after a look at the list) anywhere a client can see.
  v1::ListJobsResponse jobs;
  grpc::ClientContext ctx;
  ASSERT_TRUE(cluster.stub().ListJobs(&ctx, v1::ListJobsRequest(), &jobs).ok());
  EXPECT_EQ(jobs.jobs_size(), 0);
  EXPECT_EQ(cluster.Stats().jobs_refused_memory(), 1);
  EXPECT_EQ(cluster.Stats().memory_reserved_bytes(), 0);
  // A job that fits still renders.
  absl::StatusOr<client::Submitted> small = client::Submit(Call(cluster), Job(scene, 64, 48, 16));
  ASSERT_TRUE(small.ok()) << small.status();
  absl::StatusOr<v1::JobStatus> done = cluster.WaitForJob(small->job_id);
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->state(), v1::JOB_STATE_COMPLETED) << done->error();
}

// How many jobs the soak pushes through (TILECAST_SOAK_JOBS overrides, for a quick run).
int SoakJobs() {
  const char* env = std::getenv("TILECAST_SOAK_JOBS");
  return env != nullptr ? std::max(1, std::atoi(env)) : 10000;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, size_t(p * double(values.size())))];
}

TEST(Soak, TenThousandSmallJobsLeaveTheCoordinatorsMemoryWhereItStarted) {
  // Retention keeps 500 finished jobs; the rest are removed (records, tiles and images) as the
  // soak goes on, which is what keeps memory and disk flat.
  Cluster cluster({"--retain-jobs", "500", "--max-queued-jobs", "64"});
  cluster.AddWorker(2);
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const client::CallOptions call = Call(cluster);
  const int total = SoakJobs();
  constexpr int kWave = 50;  // Submitted back to back, then waited for.
  const absl::Duration budget = ScaledTimeout(absl::Seconds(420));
  const absl::Time start = absl::Now();
  int64_t start_rss = -1, peak_rss = 0, end_rss = 0;
  std::vector<double> page_ms;
  int submitted = 0;
  while (submitted < total && absl::Now() - start < budget) {
    std::string last;
    for (int i = 0; i < kWave && submitted < total; ++i, ++submitted) {
      absl::StatusOr<client::Submitted> job = client::Submit(call, Job(scene, 8, 8, 8));
      ASSERT_TRUE(job.ok()) << "job " << submitted << ": " << job.status();
      last = job->job_id;
    }
    absl::StatusOr<v1::JobStatus> done = cluster.WaitForJob(last, absl::Seconds(60));
    ASSERT_TRUE(done.ok()) << done.status();
    ASSERT_EQ(done->state(), v1::JOB_STATE_COMPLETED) << done->error();
    // The first page of the history and the one after it, as a dashboard would ask for them.
    std::string token;
    for (int page = 0; page < 2; ++page) {
      grpc::ClientContext ctx;
      v1::ListJobsRequest request;
      request.set_page_size(100);
      request.set_page_token(token);
      v1::ListJobsResponse response;
      const auto t0 = std::chrono::steady_clock::now();
      const grpc::Status s = cluster.stub().ListJobs(&ctx, request, &response);
      page_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      ASSERT_TRUE(s.ok()) << s.error_message();
      ASSERT_LE(response.jobs_size(), 100);
      token = response.next_page_token();
    }
    const int64_t rss = RssBytes(cluster.coordinator().pid());
    // The start is taken once the coordinator has done every kind of work once (first wave).
    if (start_rss < 0) start_rss = rss;
    peak_rss = std::max(peak_rss, rss);
    end_rss = rss;
  }
  const double seconds = absl::ToDoubleSeconds(absl::Now() - start);
  // Everything but the retained jobs is gone, from the list as from the disk.
  absl::SleepFor(absl::Milliseconds(1500));  // Retention runs once a second.
  int listed = 0;
  std::string token;
  for (int page = 0; page < 20; ++page) {
    grpc::ClientContext ctx;
    v1::ListJobsRequest request;
    request.set_page_size(1000);
    request.set_page_token(token);
    v1::ListJobsResponse response;
    ASSERT_TRUE(cluster.stub().ListJobs(&ctx, request, &response).ok());
    listed += response.jobs_size();
    token = response.next_page_token();
    if (token.empty()) break;
  }
  int images = 0;
  for (const auto& entry : fs::directory_iterator(cluster.dir() / "data" / "images")) {
    images += entry.is_regular_file() ? 1 : 0;
  }
  std::cout << "soak: " << submitted << " jobs in " << seconds << " s ("
            << double(submitted) / seconds << " jobs/s); coordinator RSS start " << start_rss / kMiB
            << " MiB, peak " << peak_rss / kMiB << " MiB, end " << end_rss / kMiB
            << " MiB; ListJobs page p50 " << Percentile(page_ms, 0.5) << " ms, p99 "
            << Percentile(page_ms, 0.99) << " ms, max " << Percentile(page_ms, 1.0)
            << " ms; jobs listed " << listed << ", images " << images << ", expired "
            << cluster.Stats().jobs_expired() << "\n";
  EXPECT_EQ(submitted, total) << "the soak ran out of its time budget";
  if (!kAddressSanitizer) {
    EXPECT_LE(end_rss - start_rss, 32 * kMiB);
  } else {
    // AddressSanitizer keeps freed memory in its quarantine (256 MiB by default) to catch uses
    // after free, so RSS there says nothing about the coordinator; LeakSanitizer checks it.
    std::cout << "soak: RSS bound not checked under AddressSanitizer\n";
  }
  EXPECT_LT(Percentile(page_ms, 0.99), 100.0);
  EXPECT_LE(listed, 500 + kWave);
  EXPECT_LE(images, 500 + kWave);
  EXPECT_GE(cluster.Stats().jobs_expired(), submitted - 500 - kWave);
  // A clean exit: under the sanitizer build, LeakSanitizer reports leaks at exit and fails it.
  cluster.coordinator().Signal(SIGTERM);
  const std::optional<int> exit = cluster.coordinator().Wait(ScaledTimeout(absl::Seconds(30)));
  ASSERT_TRUE(exit.has_value());
  EXPECT_EQ(*exit, 0) << cluster.coordinator().log_text().substr(0, 20000);
  EXPECT_EQ(cluster.coordinator().log_text().find("LeakSanitizer"), std::string::npos);
}

}  // namespace
}  // namespace tilecast::testing
