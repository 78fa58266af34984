// The worker's disk under faults, end to end: real coordinator / worker processes on 127.0.0.1.
// A worker whose cache sits on a small filesystem (a tmpfs the test mounts; needs root, as in
// CI) reports the full disk as RESOURCE_EXHAUSTED naming its cache folder, and the job completes
// on another worker; a killed worker's half-written files are gone once it starts again; the
// --disk-cache-mb bound evicts old bundles so that the folder stays under it.
#include <gtest/gtest.h>
#include <sys/mount.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "tests/integration/harness.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

// Unmounts on every way out of the test, failures included. MNT_DETACH: a worker still running
// (the Cluster kills them after this guard has gone) keeps it busy, and a plain umount would
// leave the mount behind.
class TmpfsMount {
 public:
  // Mounts a tmpfs of `size` (mount(8) syntax, e.g. "1m") on `dir`; ok() says whether it worked.
  TmpfsMount(const fs::path& dir, const std::string& size) : dir_(dir) {
    fs::create_directories(dir);
    const std::string options = "size=" + size + ",mode=0755";
    if (::mount("tilecast-faults", dir.c_str(), "tmpfs", 0, options.c_str()) == 0) {
      mounted_ = true;
    } else {
      error_ = errno;
    }
  }
  ~TmpfsMount() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  TmpfsMount(const TmpfsMount&) = delete;
  TmpfsMount& operator=(const TmpfsMount&) = delete;

  bool ok() const { return mounted_; }
  std::string why() const {
    return absl::StrCat(
        "mount -t tmpfs on ", dir_.string(), ": ", std::strerror(error_),
        error_ == EPERM ? " (the test mounts a small filesystem: run it as root)" : "");
  }

 private:
  fs::path dir_;
  bool mounted_ = false;
  int error_ = 0;
};

// WriteTestScene's scene with its mesh padded with OBJ comments to `mesh_bytes`: the same image,
// a file as large as the test needs. `tag` makes the bytes (and so the bundle) differ.
fs::path WriteLargeScene(const fs::path& dir, int64_t mesh_bytes, const std::string& tag) {
  const fs::path scene = WriteTestScene(dir);
  std::ofstream mesh(dir / "meshes" / "quad.obj", std::ios::app);
  const std::string line = "# padding " + tag + " " + std::string(100, '.') + "\n";
  for (int64_t n = 0; n < mesh_bytes; n += int64_t(line.size())) mesh << line;
  return scene;
}

client::JobRequest Job(const fs::path& scene) {
  client::JobRequest r;
  r.scene = scene;
  r.width = 64;
  r.height = 48;
  r.tile_size = 8;  // 48 tiles: both workers are sent some.
  r.format = "exr";
  return r;
}

std::string SubmitOrDie(Cluster& cluster, const fs::path& scene) {
  auto job = client::Submit(Call(cluster), Job(scene));
  EXPECT_TRUE(job.ok()) << job.status();
  return job.ok() ? job->job_id : "";
}

// `du -sk`: what the folder takes on disk, as an operator would check it.
int64_t DiskUsageBytes(const fs::path& dir) {
  const std::string command = "du -sk '" + dir.string() + "'";
  FILE* du = ::popen(command.c_str(), "r");
  if (du == nullptr) return -1;
  long long kib = -1;
  if (std::fscanf(du, "%lld", &kib) != 1) kib = -1;
  ::pclose(du);
  return kib < 0 ? -1 : int64_t(kib) * 1024;
}

TEST(FaultsWorkerDisk, AFullWorkerCacheSendsTheTilesToAnotherWorkerAndNamesTheFullDisk) {
  const fs::path scene_dir = MakeTempDir("faults-disk-scene");
  const fs::path scene = WriteLargeScene(scene_dir, 3 << 20, "full");  // 3 MiB mesh ...
  // No speculative duplicates: the tiles leased to the full worker reach the other worker only
  // through its failure report, never as copies that finish the job before the report arrives.
  Cluster cluster({"--no-duplicates"});
  // ... and worker 0's --cache-dir (the harness's <cluster>/worker0) on a 1 MiB filesystem.
  const fs::path full_cache = cluster.dir() / "worker0";
  TmpfsMount mount(full_cache, "1m");
  ASSERT_TRUE(mount.ok()) << mount.why();
  cluster.AddWorker(1, {"--name", "full"});
  cluster.AddWorker(1, {"--name", "roomy"});
  ASSERT_TRUE(cluster.WaitForWorkers(2)) << cluster.Logs();

  const std::string job = SubmitOrDie(cluster, scene);
  auto done = cluster.WaitForJob(job);
  ASSERT_TRUE(done.ok()) << done.status();
  ASSERT_EQ(done->state(), v1::JOB_STATE_COMPLETED) << done->error() << cluster.Logs();
  ExpectSameAsLocal(cluster, job, scene);

  // Every tile came from the roomy worker.
  const std::optional<v1::WorkerStatus> roomy = cluster.FindWorker("roomy");
  ASSERT_TRUE(roomy.has_value());
  ASSERT_EQ(done->worker_tiles_size(), 1) << done->DebugString();
  EXPECT_EQ(done->worker_tiles(0).worker_id(), roomy->worker_id());
  EXPECT_EQ(done->worker_tiles(0).tiles(), done->tiles_total());

  // The full worker said why, naming its cache folder, and the coordinator heard it as
  // RESOURCE_EXHAUSTED (code 8), not as a digest mismatch.
  const std::string why = absl::StrCat("worker cache \"", full_cache.string(),
                                       "\": no space left on device writing \"meshes/quad.obj\"");
  EXPECT_NE(cluster.worker(0).log_text().find(why), std::string::npos) << cluster.Logs();
  EXPECT_NE(cluster.worker(0).log_text().find("free space or lower --disk-cache-mb"),
            std::string::npos);
  const std::string coordinator_log = cluster.coordinator().log_text();
  EXPECT_NE(coordinator_log.find(absl::StrCat("event=job_failure job=", job)), std::string::npos);
  EXPECT_NE(coordinator_log.find("code=8 error=\"" + why), std::string::npos) << coordinator_log;
  EXPECT_EQ(coordinator_log.find("digest mismatch"), std::string::npos);
  // Nothing half written is left on the full filesystem.
  for (const auto& e : fs::recursive_directory_iterator(full_cache)) {
    EXPECT_EQ(e.path().filename().string().find(".part"), std::string::npos) << e.path();
  }
  if (!::testing::Test::HasFailure()) fs::remove_all(scene_dir);
}

TEST(FaultsWorkerDisk, WhatAKilledWorkerLeftHalfWrittenIsRemovedAtStart) {
  Cluster cluster;
  const fs::path cache = cluster.dir() / "worker0";  // AddWorker's --cache-dir for worker 0.
  const std::string digest(64, 'a');
  const fs::path part = cache / "files" / (digest + ".part3");
  const fs::path bundle = cache / "bundles" / std::string(64, 'b');
  const fs::path stored = cache / "files" / std::string(64, 'c');
  fs::create_directories(cache / "files");
  fs::create_directories(bundle / "meshes");
  std::ofstream(part) << std::string(5000, 'x');      // A download cut short ...
  std::ofstream(bundle / "meshes" / "a.obj") << "v";  // ... a layout maybe cut short ...
  std::ofstream(stored) << "kept";                    // ... and a file that was complete.

  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  ASSERT_TRUE(WaitFor(
      [&] {
        return cluster.worker(0).log_text().find("event=disk_cache_ready") != std::string::npos;
      },
      ScaledTimeout(absl::Seconds(10))));
  EXPECT_FALSE(fs::exists(part));
  EXPECT_FALSE(fs::exists(bundle));
  EXPECT_TRUE(fs::exists(stored));
  const std::string log = cluster.worker(0).log_text();
  EXPECT_NE(log.find("event=disk_cache_leftover_removed dir=" + cache.string() + " path=files/" +
                     digest + ".part3"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("path=bundles/" + std::string(64, 'b')), std::string::npos) << log;
  EXPECT_NE(log.find("files=1 bytes=4096"), std::string::npos) << log;

  // And the worker renders as usual over what is left.
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const std::string job = SubmitOrDie(cluster, scene);
  auto done = cluster.WaitForJob(job);
  ASSERT_TRUE(done.ok()) << done.status();
  ExpectSameAsLocal(cluster, job, scene);
}

TEST(FaultsWorkerDisk, TheDiskCacheBoundEvictsTheOlderBundle) {
  const fs::path scene_dir = MakeTempDir("faults-disk-bound");
  // Two bundles of ~2 MiB each under a 3 MiB bound: the second fits only if the first goes.
  const fs::path first = WriteLargeScene(scene_dir / "first", 2 << 20, "first");
  const fs::path second = WriteLargeScene(scene_dir / "second", 2 << 20, "second");
  constexpr int64_t kBoundBytes = int64_t(3) << 20;
  Cluster cluster;
  cluster.AddWorker(1, {"--disk-cache-mb", "3", "--name", "bounded"});
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  const fs::path cache = cluster.dir() / "worker0";

  const std::string job1 = SubmitOrDie(cluster, first);
  auto done1 = cluster.WaitForJob(job1);
  ASSERT_TRUE(done1.ok()) << done1.status();
  ExpectSameAsLocal(cluster, job1, first);
  const int64_t after_first = DiskUsageBytes(cache);
  EXPECT_GT(after_first, int64_t(2) << 20);
  EXPECT_LE(after_first, kBoundBytes);

  const std::string job2 = SubmitOrDie(cluster, second);
  auto done2 = cluster.WaitForJob(job2);
  ASSERT_TRUE(done2.ok()) << done2.status();
  ExpectSameAsLocal(cluster, job2, second);
  const int64_t after_second = DiskUsageBytes(cache);
  EXPECT_GT(after_second, int64_t(2) << 20);
  EXPECT_LE(after_second, kBoundBytes) << "du -sk " << cache;

  // The heartbeat reports the eviction and the bytes kept.
  const auto counters = [&] {
    const std::optional<v1::WorkerStatus> w = cluster.FindWorker("bounded");
    return w.has_value() ? w->counters() : v1::WorkerCounters();
  };
  EXPECT_TRUE(WaitFor([&] { return counters().disk_cache_evictions() >= 1; },
                      ScaledTimeout(absl::Seconds(10))))
      << counters().DebugString();
  EXPECT_GT(counters().disk_cache_bytes(), int64_t(2) << 20);
  EXPECT_LE(counters().disk_cache_bytes(), kBoundBytes);
  if (!::testing::Test::HasFailure()) fs::remove_all(scene_dir);
}

}  // namespace
}  // namespace tilecast::testing
