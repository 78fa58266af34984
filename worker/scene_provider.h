// Makes jobs' scenes ready OFF the render threads: fetching a bundle's files, parsing the scene
// and building its BVH take seconds for a large scene, and on a render thread they would stall
// every other job's tiles behind them. Requests run on the provider's own threads, through the
// SceneCache (a cached scene costs nothing; concurrent requests for one bundle wait for one
// build), and each is reported once through `on_done` (from a provider thread, no lock held).
//
// BundleSceneBuilder is the real build: FetchBlob for each missing file, lay the bundle out in
// the cache folder, load, BuildRenderScene. Tests pass their own BuildFunction.
#pragma once

#include <atomic>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/sync/sync.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/disk_cache.h"
#include "worker/scene_cache.h"
#include "worker/session.h"

namespace tilecast::worker {

class SceneProvider {
 public:
  using BuildFunction = std::function<absl::StatusOr<SceneCache::Built>(const SceneRequest&)>;
  // `built` false: the cache already held the scene (or another request was building it).
  using DoneCallback = std::function<void(
      BuildTicket, absl::StatusOr<std::shared_ptr<const RenderScene>> scene, bool built)>;

  SceneProvider(SceneCache* cache, BuildFunction build, int threads, DoneCallback on_done);
  ~SceneProvider();  // Stop().
  SceneProvider(const SceneProvider&) = delete;
  SceneProvider& operator=(const SceneProvider&) = delete;

  void Request(SceneRequest request);
  // Drops requests not yet started and joins the threads (a build under way runs to its end;
  // Embree offers no way to stop it). Dropped requests are not reported.
  void Stop();

 private:
  void BuildLoop();
  bool HasWorkOrStopping() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return stopping_ || !queue_.empty();
  }

  SceneCache* const cache_;
  const BuildFunction build_;
  const DoneCallback on_done_;
  Mutex mu_;
  std::deque<SceneRequest> queue_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;  // Written only by the constructor and Stop().
};

// Fetches a bundle's files from the coordinator into `cache_dir` (files/<digest>, laid out under
// bundles/<bundle digest>/) and builds the scene. The files on disk are bounded by
// `disk_limit_bytes` (0: unbounded; see DiskCache). A full disk or the bound is
// RESOURCE_EXHAUSTED naming the cache folder: the worker's own trouble, not the scene's.
// Thread-safe.
class BundleSceneBuilder {
 public:
  BundleSceneBuilder(v1::WorkerService::Stub* stub, std::filesystem::path cache_dir,
                     absl::Duration rpc_timeout, int64_t disk_limit_bytes = 0)
      : stub_(stub),
        cache_dir_(std::move(cache_dir)),
        rpc_timeout_(rpc_timeout),
        disk_(cache_dir_, disk_limit_bytes) {}

  absl::StatusOr<SceneCache::Built> Build(const SceneRequest& request);

  int64_t files_fetched() const { return files_fetched_; }
  int64_t bytes_fetched() const { return bytes_fetched_; }
  DiskCache& disk() { return disk_; }
  const DiskCache& disk() const { return disk_; }

 private:
  // Makes files/<file.digest> hold the file: already there, or reserved in the disk cache,
  // downloaded and verified. `*out_of_space`: the filesystem itself was full.
  absl::Status FetchFile(const v1::BundleFile& file, const std::filesystem::path& dest,
                         bool* out_of_space);
  absl::Status Download(const v1::BundleFile& file, const std::filesystem::path& dest,
                        bool* out_of_space);
  // What a failed write, rename, link or copy tells the user: ENOSPC/EDQUOT as
  // RESOURCE_EXHAUSTED naming the cache folder (and `*out_of_space` set), else INTERNAL naming
  // `path`. `progress`: e.g. " (wrote 10 of 20 bytes)".
  absl::Status DiskError(int error, const std::string& doing, const v1::BundleFile& file,
                         const std::filesystem::path& path, const std::string& progress,
                         bool* out_of_space) const;
  // Links (or copies) the bundle's files into `dir`; `*copied_bytes` what copies took.
  absl::Status LayOut(const SceneRequest& request, const std::filesystem::path& dir,
                      int64_t* copied_bytes);

  v1::WorkerService::Stub* const stub_;
  const std::filesystem::path cache_dir_;
  const absl::Duration rpc_timeout_;
  DiskCache disk_;
  // Names each download's temporary file uniquely: two builds may fetch the same file at once.
  std::atomic<uint64_t> file_seq_{0};
  std::atomic<int64_t> files_fetched_{0}, bytes_fetched_{0};
};

}  // namespace tilecast::worker
