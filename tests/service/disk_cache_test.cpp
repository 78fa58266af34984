// DiskCache, the bookkeeping of the worker's files on disk: what a start finds and removes, which
// files go first when a download needs room (least recently used, never one a build holds, with
// the bundle folders linking it), what is refused and how it is named. Real files in a temp
// folder; the thread test checks the books against the folder after concurrent builds.
#include "worker/disk_cache.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <fstream>
#include <set>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"

namespace tilecast::worker {
namespace {

namespace fs = std::filesystem;

constexpr int64_t kKiB = 1024;

std::string Digest(int i) { return absl::StrFormat("%064x", i); }

class DiskCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           absl::StrCat("tilecast-disk-cache-", getpid(), "-", absl::ToUnixMicros(absl::Now()));
    fs::create_directories(dir_ / "files");
    fs::create_directories(dir_ / "bundles");
  }
  void TearDown() override { fs::remove_all(dir_); }

  void WriteFile(const fs::path& path, int64_t size) {
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << std::string(size_t(size), 'x');
  }
  // What a build does for one new file: reserve, "download", commit.
  absl::Status Store(DiskCache& cache, int i, int64_t size) {
    if (absl::Status s = cache.Reserve(size, absl::StrCat("file", i)); !s.ok()) return s;
    WriteFile(dir_ / "files" / Digest(i), size);
    cache.Commit(Digest(i), size);
    return absl::OkStatus();
  }
  bool Stored(int i) const { return fs::exists(dir_ / "files" / Digest(i)); }
  // Bytes of the regular files under the cache folder, counted once per inode, in whole blocks.
  int64_t OnDisk() const {
    int64_t total = 0;
    std::set<std::pair<dev_t, ino_t>> seen;
    for (const auto& e : fs::recursive_directory_iterator(dir_)) {
      struct stat st {};
      if (!e.is_regular_file() || ::stat(e.path().c_str(), &st) != 0) continue;
      if (seen.insert({st.st_dev, st.st_ino}).second) total += DiskCache::OnDisk(st.st_size);
    }
    return total;
  }

  fs::path dir_;
};

TEST_F(DiskCacheTest, RecoverRemovesLeftoversAndIndexesStoredFiles) {
  WriteFile(dir_ / "files" / Digest(1), 10 * kKiB);
  WriteFile(dir_ / "files" / (Digest(2) + ".part3"), 7 * kKiB);     // A killed download.
  WriteFile(dir_ / "files" / "notes.txt", 1);                       // Not the cache's.
  WriteFile(dir_ / "bundles" / Digest(9) / "meshes" / "a.obj", 1);  // Maybe cut short.
  DiskCache cache(dir_, 0);
  absl::StatusOr<DiskCache::Recovered> r = cache.Recover();
  ASSERT_TRUE(r.ok()) << r.status();
  std::vector<std::string> removed = r->removed;
  std::sort(removed.begin(), removed.end());
  EXPECT_EQ(removed,
            (std::vector<std::string>{"bundles/" + Digest(9), "files/" + Digest(2) + ".part3"}));
  EXPECT_EQ(r->removed_bytes, 8 * kKiB);
  EXPECT_EQ(r->files, 1);
  EXPECT_EQ(r->bytes, 12 * kKiB);  // 10 KiB in whole 4 KiB blocks.
  EXPECT_EQ(cache.bytes(), 12 * kKiB);
  EXPECT_TRUE(Stored(1));
  EXPECT_FALSE(fs::exists(dir_ / "files" / (Digest(2) + ".part3")));
  EXPECT_FALSE(fs::exists(dir_ / "bundles" / Digest(9)));
  EXPECT_TRUE(fs::exists(dir_ / "files" / "notes.txt"));
  EXPECT_TRUE(fs::is_directory(dir_ / "bundles"));
}

TEST_F(DiskCacheTest, RecoverEvictsTheOldestDownToALoweredBound) {
  const auto now = fs::file_time_type::clock::now();
  for (int i = 1; i <= 3; ++i) {
    WriteFile(dir_ / "files" / Digest(i), 4 * kKiB);
    // File 2 oldest, then 3, then 1.
    const int age_s[] = {0, 10, 30, 20};
    fs::last_write_time(dir_ / "files" / Digest(i), now - std::chrono::seconds(age_s[i]));
  }
  DiskCache cache(dir_, 8 * kKiB);
  absl::StatusOr<DiskCache::Recovered> r = cache.Recover();
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->evicted, 1);
  EXPECT_EQ(r->files, 2);
  EXPECT_FALSE(Stored(2));
  EXPECT_TRUE(Stored(1));
  EXPECT_TRUE(Stored(3));
  EXPECT_EQ(cache.bytes(), 8 * kKiB);
  EXPECT_EQ(cache.evictions(), 1);
}

TEST_F(DiskCacheTest, ReserveEvictsTheLeastRecentlyUsedUnheldFileAndItsBundleFolders) {
  DiskCache cache(dir_, 12 * kKiB);
  ASSERT_TRUE(cache.Recover().ok());
  ASSERT_TRUE(Store(cache, 1, 4 * kKiB).ok());
  ASSERT_TRUE(Store(cache, 2, 4 * kKiB).ok());
  ASSERT_TRUE(Store(cache, 3, 4 * kKiB).ok());
  // Bundle A links file 1; using it again makes file 2 the least recently used.
  fs::create_directories(dir_ / "bundles" / "A");
  fs::create_hard_link(dir_ / "files" / Digest(1), dir_ / "bundles" / "A" / "scene.json");
  cache.NoteBundle("A", {Digest(1)}, 0);
  { DiskCache::Hold use = cache.HoldFiles({Digest(1)}); }
  ASSERT_TRUE(Store(cache, 4, 4 * kKiB).ok());
  EXPECT_FALSE(Stored(2));
  EXPECT_TRUE(Stored(1) && Stored(3) && Stored(4));
  EXPECT_EQ(cache.evictions(), 1);
  EXPECT_EQ(cache.bytes(), 12 * kKiB);
  // Next out is file 3, then file 1, whose bundle folder goes with it (a link keeps the bytes).
  ASSERT_TRUE(Store(cache, 5, 8 * kKiB).ok());
  EXPECT_FALSE(Stored(3));
  EXPECT_FALSE(Stored(1));
  EXPECT_FALSE(fs::exists(dir_ / "bundles" / "A"));
  EXPECT_TRUE(Stored(4) && Stored(5));
  EXPECT_EQ(cache.evictions(), 3);
  EXPECT_EQ(cache.bytes(), 12 * kKiB);
  EXPECT_EQ(OnDisk(), cache.bytes());
}

TEST_F(DiskCacheTest, HeldFilesStayAndWhatCannotFitIsRefusedNamingTheBound) {
  DiskCache cache(dir_, 3 * kKiB * 1024);  // 3 MiB.
  ASSERT_TRUE(cache.Recover().ok());
  DiskCache::Hold build = cache.HoldFiles({Digest(1), Digest(2)});
  ASSERT_TRUE(Store(cache, 1, 2 * kKiB * 1024).ok());
  // The same build's second file: its first may not go, so the two cannot fit.
  const absl::Status s = cache.Reserve(2 * kKiB * 1024, "meshes/big.obj");
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(s.message(), "worker cache \"" + dir_.string() +
                             "\": \"meshes/big.obj\" (2097152 bytes) does not fit within "
                             "--disk-cache-mb 3 (3145728 bytes): 2097152 bytes are held by the "
                             "scenes being built; raise --disk-cache-mb");
  EXPECT_TRUE(Stored(1));
  EXPECT_EQ(cache.evictions(), 0);
  EXPECT_EQ(cache.bytes(), 2 * kKiB * 1024);  // The refused reservation took nothing.
}

TEST_F(DiskCacheTest, ReleasedFilesMayGoAndUnreserveGivesTheRoomBack) {
  DiskCache cache(dir_, 8 * kKiB);
  ASSERT_TRUE(cache.Recover().ok());
  {
    DiskCache::Hold build = cache.HoldFiles({Digest(1)});
    ASSERT_TRUE(Store(cache, 1, 8 * kKiB).ok());
    EXPECT_EQ(cache.Reserve(1, "x").code(), absl::StatusCode::kResourceExhausted);
  }
  ASSERT_TRUE(cache.Reserve(4 * kKiB, "y").ok());  // File 1 is no longer held: it goes.
  EXPECT_FALSE(Stored(1));
  EXPECT_EQ(cache.bytes(), 4 * kKiB);
  cache.Unreserve(4 * kKiB);  // That download failed.
  EXPECT_EQ(cache.bytes(), 0);
}

TEST_F(DiskCacheTest, UnboundedNeverEvictsButAFullFilesystemEvictsEverythingUnheld) {
  DiskCache cache(dir_, 0);
  ASSERT_TRUE(cache.Recover().ok());
  for (int i = 1; i <= 4; ++i) ASSERT_TRUE(Store(cache, i, 64 * kKiB).ok());
  EXPECT_EQ(cache.evictions(), 0);
  EXPECT_EQ(cache.bytes(), 4 * 64 * kKiB);
  DiskCache::Hold build = cache.HoldFiles({Digest(3)});
  EXPECT_EQ(cache.EvictAllUnheld(), 3 * 64 * kKiB);
  EXPECT_TRUE(Stored(3));
  EXPECT_FALSE(Stored(1) || Stored(2) || Stored(4));
  EXPECT_EQ(cache.evictions(), 3);
}

TEST_F(DiskCacheTest, ABundleCopyCountsAndGoesWithItsFile) {
  DiskCache cache(dir_, 0);
  ASSERT_TRUE(cache.Recover().ok());
  ASSERT_TRUE(Store(cache, 1, 4 * kKiB).ok());
  WriteFile(dir_ / "bundles" / "B" / "scene.json", 4 * kKiB);  // A copy, not a link.
  cache.NoteBundle("B", {Digest(1)}, 4 * kKiB);
  EXPECT_EQ(cache.bytes(), 8 * kKiB);
  cache.Forget(Digest(1));  // Damaged: neither it nor the bundle laid out from it stays.
  EXPECT_FALSE(Stored(1));
  EXPECT_FALSE(fs::exists(dir_ / "bundles" / "B"));
  EXPECT_EQ(cache.bytes(), 0);
}

TEST_F(DiskCacheTest, ConcurrentBuildsKeepTheBooksAndTheBound) {
  constexpr int64_t kLimit = 64 * kKiB;
  DiskCache cache(dir_, kLimit);
  ASSERT_TRUE(cache.Recover().ok());
  std::vector<std::thread> threads;
  std::atomic<int> refused{0};
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 40; ++round) {
        // Each build: two files, one shared by all threads, one of its own.
        const int shared = round % 5, own = 100 + t * 1000 + round;
        DiskCache::Hold hold = cache.HoldFiles({Digest(shared), Digest(own)});
        for (int i : {shared, own}) {
          if (Stored(i) && i == shared) continue;
          if (!cache.Reserve(8 * kKiB, "f").ok()) {
            ++refused;
            continue;
          }
          const fs::path temp = dir_ / "files" / absl::StrCat(Digest(i), ".part", t);
          WriteFile(temp, 8 * kKiB);
          fs::rename(temp, dir_ / "files" / Digest(i));
          cache.Commit(Digest(i), 8 * kKiB);
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_LE(cache.bytes(), kLimit);
  EXPECT_EQ(cache.bytes(), OnDisk());
  EXPECT_GT(cache.evictions(), 0);
  EXPECT_EQ(refused.load(), 0);  // 4 builds x 2 files x 8 KiB always fit in 64 KiB.
}

}  // namespace
}  // namespace tilecast::worker
