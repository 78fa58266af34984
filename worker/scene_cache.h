// The worker's cache of ready-to-trace scenes, keyed by bundle digest and bounded by a memory
// budget (least recently used first out; scenes in use are never evicted). A hit costs nothing:
// no file transfer, no parse, no BVH build. Thread-safe; concurrent requests for the same scene
// wait for one build.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/sync/sync.h"
#include "worker/core/render.h"

namespace tilecast::worker {

class SceneCache {
 public:
  struct Built {
    std::shared_ptr<const RenderScene> scene;
    int64_t bytes = 0;  // Estimated memory: geometry plus the BVH Embree allocated.
  };
  using Builder = std::function<absl::StatusOr<Built>()>;

  explicit SceneCache(int64_t budget_bytes) : budget_bytes_(budget_bytes) {}

  // Returns the cached scene for `digest`, or runs `build` (on the calling thread) and caches
  // it. `*hit` says which. Failures are not cached.
  absl::StatusOr<std::shared_ptr<const RenderScene>> Get(const std::string& digest,
                                                         const Builder& build, bool* hit);

  // Evicts unused scenes while over budget (a scene in use when it was inserted may have kept
  // the cache over budget; the worker calls this when a job ends).
  void Trim();

  int64_t bytes() const;
  int32_t size() const;
  // Digests of the built scenes, at most `limit` (the heartbeat reports them).
  std::vector<std::string> Digests(size_t limit) const;
  int64_t evictions() const;

 private:
  struct Entry {
    std::shared_ptr<const RenderScene> scene;  // Null while building.
    int64_t bytes = 0;
    uint64_t last_use = 0;
  };
  void EvictLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const int64_t budget_bytes_;
  mutable Mutex mu_;
  std::map<std::string, Entry> entries_ ABSL_GUARDED_BY(mu_);
  int64_t bytes_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t evictions_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t clock_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace tilecast::worker
