#include "worker/scene_cache.h"

namespace tilecast::worker {

absl::StatusOr<std::shared_ptr<const RenderScene>> SceneCache::Get(const std::string& digest,
                                                                   const Builder& build,
                                                                   bool* hit) {
  {
    MutexLock lock(&mu_);
    // Another thread may be building it (a placeholder entry without a scene): wait for that.
    const auto not_building = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
      auto it = entries_.find(digest);
      return it == entries_.end() || it->second.scene != nullptr;
    };
    mu_.Await(absl::Condition(&not_building));
    if (auto it = entries_.find(digest); it != entries_.end()) {
      it->second.last_use = ++clock_;
      *hit = true;
      return it->second.scene;
    }
    entries_[digest];  // Placeholder: building.
  }
  absl::StatusOr<Built> built = build();  // Without the lock: other scenes stay available.
  MutexLock lock(&mu_);
  if (!built.ok()) {
    // Waiters wake (the mutex re-evaluates their condition) and one of them builds anew.
    entries_.erase(digest);
    return built.status();
  }
  Entry& e = entries_[digest];
  e.scene = built->scene;
  e.bytes = built->bytes;
  e.last_use = ++clock_;
  bytes_ += e.bytes;
  EvictLocked();
  *hit = false;
  return built->scene;
}

void SceneCache::EvictLocked() {
  while (bytes_ > budget_bytes_) {
    auto victim = entries_.end();
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      // use_count 1: only the cache holds it, no job is rendering with it.
      if (it->second.scene == nullptr || it->second.scene.use_count() > 1) continue;
      if (victim == entries_.end() || it->second.last_use < victim->second.last_use) victim = it;
    }
    if (victim == entries_.end()) return;  // Everything is in use; over budget for now.
    bytes_ -= victim->second.bytes;
    ++evictions_;
    entries_.erase(victim);
  }
}

void SceneCache::Trim() {
  MutexLock lock(&mu_);
  EvictLocked();
}

int64_t SceneCache::bytes() const {
  MutexLock lock(&mu_);
  return bytes_;
}

std::vector<std::string> SceneCache::Digests(size_t limit) const {
  MutexLock lock(&mu_);
  std::vector<std::string> digests;
  for (const auto& [digest, entry] : entries_) {
    if (digests.size() == limit) break;
    if (entry.scene != nullptr) digests.push_back(digest);
  }
  return digests;
}

int32_t SceneCache::size() const {
  MutexLock lock(&mu_);
  int32_t n = 0;
  for (const auto& [d, e] : entries_) n += e.scene != nullptr;
  return n;
}

int64_t SceneCache::evictions() const {
  MutexLock lock(&mu_);
  return evictions_;
}

}  // namespace tilecast::worker
