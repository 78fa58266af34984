// The bookkeeping of the worker's scene files on disk (--cache-dir): files/<digest> holds each
// downloaded bundle file once, bundles/<bundle digest>/<path> lays a bundle out as hard links
// to them. The files are bounded by --disk-cache-mb: before a download, the least recently
// used files that no build holds are deleted (with the bundle folders that link them, since a
// link keeps the bytes on disk) until the new file fits; if it cannot fit even so, the download
// is refused with RESOURCE_EXHAUSTED naming the bound. Thread-safe.
//
//   DiskCache disk(dir, limit);
//   disk.Recover();                        // At start: leftovers out, files/ indexed.
//   DiskCache::Hold hold = disk.HoldFiles({d1, d2});  // A build's files: never evicted while held.
//   disk.Reserve(size, "mesh.ply");        // Makes room before downloading d2 ...
//   disk.Commit(d2, size) / disk.Unreserve(size);  // ... then records it, or gives the room back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/sync/sync.h"

namespace tilecast::worker {

class DiskCache {
 public:
  // `limit_bytes` 0: unbounded (the filesystem is the only bound).
  DiskCache(std::filesystem::path dir, int64_t limit_bytes);
  DiskCache(const DiskCache&) = delete;
  DiskCache& operator=(const DiskCache&) = delete;

  // What Recover() found and did, for the start-up log.
  struct Recovered {
    std::vector<std::string> removed;  // Paths relative to the cache folder.
    int64_t removed_bytes = 0;
    int files = 0;        // Files kept in files/ ...
    int64_t bytes = 0;    // ... and what they take.
    int64_t evicted = 0;  // Files deleted to get under the bound (a lowered --disk-cache-mb).
  };
  // Called once at start, before any build: deletes what an earlier run left half done (the
  // `*.part*` downloads in files/, and bundles/ whole: a laid-out bundle is only links into
  // files/, made again on use, and one cut short cannot be told from a complete one), indexes
  // the files in files/ by their modification time (touched on every use, so the order
  // survives a restart) and evicts down to the bound.
  absl::StatusOr<Recovered> Recover();

  // The files of one build, held from before their download until the scene is loaded: none of
  // them is evicted meanwhile. Releases them when destroyed.
  class Hold {
   public:
    Hold(Hold&& other) noexcept : cache_(other.cache_), digests_(std::move(other.digests_)) {
      other.cache_ = nullptr;
    }
    Hold& operator=(Hold&&) = delete;
    ~Hold();

   private:
    friend class DiskCache;
    Hold(DiskCache* cache, std::vector<std::string> digests)
        : cache_(cache), digests_(std::move(digests)) {}
    DiskCache* cache_;
    std::vector<std::string> digests_;
  };
  // Holds `digests` and marks those already stored as just used.
  Hold HoldFiles(const std::vector<std::string>& digests);

  // Makes room for a `size`-byte download (of the bundle file `name`) and reserves it.
  // RESOURCE_EXHAUSTED, naming the file and the bound, when held files leave too little room.
  absl::Status Reserve(int64_t size, const std::string& name);
  // The reserved download is stored in files/<digest>.
  void Commit(const std::string& digest, int64_t size);
  // The reserved download failed: its room is given back.
  void Unreserve(int64_t size);
  // A file of files/ that is not what it should be (wrong size): forgotten and deleted.
  void Forget(const std::string& digest);
  // `bundle` is laid out in bundles/<bundle>/ with links to `digests`, plus `copied_bytes` of
  // copies where a link could not be made (those count toward the bound too).
  void NoteBundle(const std::string& bundle, const std::vector<std::string>& digests,
                  int64_t copied_bytes);
  // The filesystem itself is full: evicts every file no build holds. Returns the bytes freed.
  int64_t EvictAllUnheld();

  int64_t limit_bytes() const { return limit_bytes_; }
  const std::filesystem::path& dir() const { return dir_; }
  int64_t bytes() const;      // Stored files, bundle copies and reserved downloads.
  int64_t evictions() const;  // Files deleted to stay within the bound (or the filesystem).

  // What a file of `size` bytes takes on disk: whole 4 KiB blocks, as `du` counts them.
  static int64_t OnDisk(int64_t size) { return (size + 4095) / 4096 * 4096; }

 private:
  struct File {
    int64_t bytes = 0;  // OnDisk(size).
    uint64_t last_use = 0;
    std::set<std::string> bundles;  // Laid-out bundles linking this file.
  };
  struct Bundle {
    std::vector<std::string> digests;
    int64_t copied_bytes = 0;
  };
  void Release(const std::vector<std::string>& digests);
  // Evicts unheld files, least recently used first, until `needed` more bytes fit (or all of
  // them while `needed` < 0). Returns the bytes freed.
  int64_t EvictLocked(int64_t needed) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void RemoveBundleLocked(const std::string& bundle) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Touch(const std::string& digest) const;

  const std::filesystem::path dir_;
  const int64_t limit_bytes_;
  mutable Mutex mu_;
  std::map<std::string, File> files_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, Bundle> bundles_ ABSL_GUARDED_BY(mu_);
  // Builds holding each digest, stored or still to be downloaded.
  std::map<std::string, int> holds_ ABSL_GUARDED_BY(mu_);
  int64_t bytes_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t evictions_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t clock_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace tilecast::worker
