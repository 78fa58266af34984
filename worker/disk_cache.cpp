#include "worker/disk_cache.h"

#include <algorithm>
#include <system_error>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/rpc/digest.h"

namespace tilecast::worker {

namespace fs = std::filesystem;

DiskCache::DiskCache(fs::path dir, int64_t limit_bytes)
    : dir_(std::move(dir)), limit_bytes_(std::max<int64_t>(0, limit_bytes)) {}

DiskCache::Hold::~Hold() {
  if (cache_ != nullptr) cache_->Release(digests_);
}

absl::StatusOr<DiskCache::Recovered> DiskCache::Recover() {
  Recovered out;
  std::error_code ec;
  struct Found {
    fs::file_time_type mtime;
    std::string digest;
    int64_t bytes;
  };
  std::vector<Found> found;
  for (fs::directory_iterator it(dir_ / "files", ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    std::error_code entry_ec;
    const bool regular = it->is_regular_file(entry_ec);
    // A download cut short (the worker was killed): `<digest>.part<pid>-<N>`, never renamed.
    if (name.find(".part") != std::string::npos) {
      const int64_t size = regular ? int64_t(it->file_size(entry_ec)) : 0;
      if (fs::remove_all(it->path(), entry_ec) == 0 || entry_ec) {
        return absl::InternalError(absl::StrCat("worker cache \"", dir_.string(), "\": removing \"",
                                                it->path().string(), "\": ", entry_ec.message()));
      }
      out.removed.push_back(absl::StrCat("files/", name));
      out.removed_bytes += OnDisk(size);
      continue;
    }
    // Anything else that is not a stored file is not the cache's: left alone, not counted.
    if (!regular || !rpc::IsHexDigest(name)) continue;
    const int64_t size = int64_t(it->file_size(entry_ec));
    const fs::file_time_type mtime = it->last_write_time(entry_ec);
    if (entry_ec) continue;
    found.push_back({mtime, name, OnDisk(size)});
  }
  if (ec) {
    return absl::InternalError(absl::StrCat("worker cache \"", dir_.string(), "\": listing \"",
                                            (dir_ / "files").string(), "\": ", ec.message()));
  }
  for (fs::directory_iterator it(dir_ / "bundles", ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code entry_ec;
    fs::remove_all(it->path(), entry_ec);
    if (entry_ec) {
      return absl::InternalError(absl::StrCat("worker cache \"", dir_.string(), "\": removing \"",
                                              it->path().string(), "\": ", entry_ec.message()));
    }
    out.removed.push_back(absl::StrCat("bundles/", it->path().filename().string()));
  }
  if (ec) {
    return absl::InternalError(absl::StrCat("worker cache \"", dir_.string(), "\": listing \"",
                                            (dir_ / "bundles").string(), "\": ", ec.message()));
  }
  std::sort(found.begin(), found.end(),
            [](const Found& a, const Found& b) { return a.mtime < b.mtime; });
  MutexLock lock(&mu_);
  for (const Found& f : found) {
    files_[f.digest] = File{f.bytes, ++clock_, {}};
    bytes_ += f.bytes;
  }
  if (limit_bytes_ > 0 && bytes_ > limit_bytes_) {
    const int64_t before = evictions_;
    EvictLocked(bytes_ - limit_bytes_);
    out.evicted = evictions_ - before;
  }
  out.files = int(files_.size());
  out.bytes = bytes_;
  return out;
}

DiskCache::Hold DiskCache::HoldFiles(const std::vector<std::string>& digests) {
  std::vector<std::string> stored;
  {
    MutexLock lock(&mu_);
    for (const std::string& d : digests) {
      ++holds_[d];
      auto it = files_.find(d);
      if (it == files_.end()) continue;
      it->second.last_use = ++clock_;
      stored.push_back(d);
    }
  }
  for (const std::string& d : stored) Touch(d);
  return Hold(this, digests);
}

void DiskCache::Release(const std::vector<std::string>& digests) {
  MutexLock lock(&mu_);
  for (const std::string& d : digests) {
    auto it = holds_.find(d);
    if (it != holds_.end() && --it->second <= 0) holds_.erase(it);
  }
}

void DiskCache::Touch(const std::string& digest) const {
  // The use order in memory is what eviction follows; the modification time carries it over a
  // restart. A file evicted meanwhile is simply not there any more.
  std::error_code ec;
  fs::last_write_time(dir_ / "files" / digest, fs::file_time_type::clock::now(), ec);
}

absl::Status DiskCache::Reserve(int64_t size, const std::string& name) {
  const int64_t needed = OnDisk(size);
  MutexLock lock(&mu_);
  if (limit_bytes_ > 0 && bytes_ + needed > limit_bytes_) {
    EvictLocked(bytes_ + needed - limit_bytes_);
    if (bytes_ + needed > limit_bytes_) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "worker cache \"%s\": \"%s\" (%d bytes) does not fit within --disk-cache-mb %.6g (%d "
          "bytes): %d bytes are held by the scenes being built; raise --disk-cache-mb",
          dir_.string(), name, size, double(limit_bytes_) / (1024 * 1024), limit_bytes_, bytes_));
    }
  }
  bytes_ += needed;
  return absl::OkStatus();
}

void DiskCache::Commit(const std::string& digest, int64_t size) {
  const int64_t bytes = OnDisk(size);
  MutexLock lock(&mu_);
  auto [it, inserted] = files_.try_emplace(digest, File{bytes, ++clock_, {}});
  // Two builds downloaded the same file at once: the second rename replaced the first's with
  // the same bytes, so its reservation is room that is not taken after all.
  if (!inserted) {
    bytes_ -= bytes;
    it->second.last_use = clock_;
  }
}

void DiskCache::Unreserve(int64_t size) {
  MutexLock lock(&mu_);
  bytes_ -= OnDisk(size);
}

void DiskCache::Forget(const std::string& digest) {
  MutexLock lock(&mu_);
  auto it = files_.find(digest);
  if (it != files_.end()) {
    for (const std::string& bundle : std::set<std::string>(it->second.bundles)) {
      RemoveBundleLocked(bundle);
    }
    bytes_ -= it->second.bytes;
    files_.erase(it);
  }
  std::error_code ec;
  fs::remove(dir_ / "files" / digest, ec);
}

void DiskCache::NoteBundle(const std::string& bundle, const std::vector<std::string>& digests,
                           int64_t copied_bytes) {
  MutexLock lock(&mu_);
  auto [it, inserted] = bundles_.try_emplace(bundle, Bundle{digests, copied_bytes});
  if (!inserted) {
    // Laid out again over a folder that was still there: only new copies add up.
    it->second.copied_bytes += copied_bytes;
    bytes_ += copied_bytes;
    return;
  }
  bytes_ += copied_bytes;
  for (const std::string& d : digests) {
    auto f = files_.find(d);
    if (f != files_.end()) f->second.bundles.insert(bundle);
  }
}

int64_t DiskCache::EvictAllUnheld() {
  MutexLock lock(&mu_);
  return EvictLocked(-1);
}

int64_t DiskCache::EvictLocked(int64_t needed) {
  std::vector<std::pair<uint64_t, std::string>> order;
  for (const auto& [digest, file] : files_) {
    if (!holds_.contains(digest)) order.emplace_back(file.last_use, digest);
  }
  std::sort(order.begin(), order.end());
  int64_t freed = 0;
  for (const auto& [last_use, digest] : order) {
    if (needed >= 0 && freed >= needed) break;
    auto it = files_.find(digest);
    if (it == files_.end()) continue;
    const int64_t before = bytes_;
    // A bundle folder links the file: deleting files/<digest> alone would free nothing.
    for (const std::string& bundle : std::set<std::string>(it->second.bundles)) {
      RemoveBundleLocked(bundle);
    }
    std::error_code ec;
    fs::remove(dir_ / "files" / digest, ec);
    if (ec) continue;  // Still on disk: still counted.
    bytes_ -= it->second.bytes;
    files_.erase(it);
    ++evictions_;
    freed += before - bytes_;
  }
  return freed;
}

void DiskCache::RemoveBundleLocked(const std::string& bundle) {
  auto it = bundles_.find(bundle);
  if (it == bundles_.end()) return;
  std::error_code ec;
  fs::remove_all(dir_ / "bundles" / bundle, ec);
  for (const std::string& d : it->second.digests) {
    auto f = files_.find(d);
    if (f != files_.end()) f->second.bundles.erase(bundle);
  }
  bytes_ -= it->second.copied_bytes;
  bundles_.erase(it);
}

int64_t DiskCache::bytes() const {
  MutexLock lock(&mu_);
  return bytes_;
}

int64_t DiskCache::evictions() const {
  MutexLock lock(&mu_);
  return evictions_;
}

}  // namespace tilecast::worker
