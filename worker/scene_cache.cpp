#include "worker/scene_cache.h"

namespace tilecast::worker {

absl::StatusOr<std::shared_ptr<const RenderScene>> SceneCache::Get(const std::string& digest,
                                                                   const Builder& build,
                                                                   bool* hit) {
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    auto it = entries_.find(digest);
    if (it == entries_.end()) break;
    if (it->second.scene != nullptr) {
      it->second.last_use = ++clock_;
      *hit = true;
      return it->second.scene;
    }
    built_.wait(lock);  // Another thread is building it.
  }
  entries_[digest];  // Placeholder: building.
  lock.unlock();
  absl::StatusOr<Built> built = build();
  lock.lock();
  if (!built.ok()) {
    entries_.erase(digest);
    built_.notify_all();
    return built.status();
  }
  Entry& e = entries_[digest];
  e.scene = built->scene;
  e.bytes = built->bytes;
  e.last_use = ++clock_;
  bytes_ += e.bytes;
  EvictLocked();
  built_.notify_all();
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
  std::lock_guard<std::mutex> lock(mu_);
  EvictLocked();
}

int64_t SceneCache::bytes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return bytes_;
}

int32_t SceneCache::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  int32_t n = 0;
  for (const auto& [d, e] : entries_) n += e.scene != nullptr;
  return n;
}

int64_t SceneCache::evictions() const {
  std::lock_guard<std::mutex> lock(mu_);
  return evictions_;
}

}  // namespace tilecast::worker
