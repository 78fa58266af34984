// The SQLite job store on real files in a temp folder: what one coordinator writes, the next
// one started on the same folder reads back.
#include "server/job_store.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"

namespace tilecast::server {
namespace {

namespace fs = std::filesystem;

class JobStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           absl::StrCat("tilecast-job-store-test-", getpid(), "-",
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::unique_ptr<JobStore> Open() {
    absl::StatusOr<std::unique_ptr<JobStore>> store = OpenSqliteJobStore(dir_ / "jobs.db");
    EXPECT_TRUE(store.ok()) << store.status();
    return store.ok() ? *std::move(store) : nullptr;
  }

  static JobRecord Job(std::string id, std::string owner = "ann", std::string request_id = "") {
    JobRecord job;
    job.id = std::move(id);
    job.owner = std::move(owner);
    job.request_id = std::move(request_id);
    job.spec.bundle_digest = std::string(64, 'a');
    job.spec.scene_path = "scene.json";
    job.spec.files = {{"scene.json", std::string(64, 'b'), 123}};
    job.spec.settings.width = 64;
    job.spec.settings.height = 32;
    job.spec.settings.spp = 4;
    job.spec.tile_size = 16;
    job.spec.priority = 7;
    job.spec.format = ImageFormat::kPng;
    job.spec.tile_precision = TilePrecision::kFloat16;
    job.spec.label = "out.png";
    job.create_time = absl::FromUnixSeconds(1000);
    job.tiles_total = 8;
    return job;
  }

  fs::path dir_;
};

TEST_F(JobStoreTest, JobsComeBackAfterReopeningWithTheirSpec) {
  {
    auto store = Open();
    ASSERT_NE(store, nullptr);
    ASSERT_TRUE(store->InsertJob(Job("job-a")).ok());
  }
  auto store = Open();
  absl::StatusOr<std::vector<RecoveredJob>> jobs = store->LoadJobs();
  ASSERT_TRUE(jobs.ok()) << jobs.status();
  ASSERT_EQ(jobs->size(), 1u);
  const JobRecord& job = (*jobs)[0].record;
  EXPECT_EQ(job.id, "job-a");
  EXPECT_EQ(job.owner, "ann");
  EXPECT_EQ(job.state, JobState::kQueued);
  EXPECT_EQ(job.spec.settings.width, 64);
  EXPECT_EQ(job.spec.settings.spp, 4);
  EXPECT_EQ(job.spec.tile_size, 16);
  EXPECT_EQ(job.spec.priority, 7);
  EXPECT_EQ(job.spec.format, ImageFormat::kPng);
  EXPECT_EQ(job.spec.tile_precision, TilePrecision::kFloat16);
  EXPECT_EQ(job.spec.label, "out.png");
  ASSERT_EQ(job.spec.files.size(), 1u);
  EXPECT_EQ(job.spec.files[0].size_bytes, 123);
  EXPECT_EQ(job.create_time, absl::FromUnixSeconds(1000));
  EXPECT_EQ(job.start_time, absl::InfinitePast());
  EXPECT_EQ(job.tiles_total, 8);
}

TEST_F(JobStoreTest, NumbersAreNeverReusedEvenAfterDeletion) {
  std::vector<uint64_t> numbers;
  {
    auto store = Open();
    for (const char* id : {"job-a", "job-b"}) numbers.push_back(*store->InsertJob(Job(id)));
    ASSERT_TRUE(store->DeleteJob(numbers.back()).ok());
  }
  auto store = Open();
  numbers.push_back(*store->InsertJob(Job("job-c")));
  EXPECT_LT(numbers[0], numbers[1]);
  EXPECT_LT(numbers[1], numbers[2]);
  EXPECT_EQ(store->LoadJobs()->size(), 2u);
}

TEST_F(JobStoreTest, StoredTilesAreCountedOnceAndReadInRowOrder) {
  uint64_t number = 0;
  {
    auto store = Open();
    number = *store->InsertJob(Job("job-a"));
    JobRecord running = Job("job-a");
    running.number = number;
    running.state = JobState::kRunning;
    running.start_time = absl::FromUnixSeconds(1001);
    ASSERT_TRUE(store->UpdateJob(running).ok());
    RenderStats rays;
    rays.primary_rays = 10;
    const std::vector<StoredTile> first = {{5, {16, 16, 32, 32}, "w-1", rays, "BBBB"},
                                           {0, {0, 0, 16, 16}, "w-2", rays, "AAAA"}};
    ASSERT_TRUE(store->PutTiles(number, first).ok());
    // A late copy of tile 5 from another worker changes nothing.
    const std::vector<StoredTile> again = {{5, {16, 16, 32, 32}, "w-3", rays, "XXXX"}};
    ASSERT_TRUE(store->PutTiles(number, again).ok());
  }
  auto store = Open();
  absl::StatusOr<std::vector<RecoveredJob>> jobs = store->LoadJobs();
  ASSERT_TRUE(jobs.ok()) << jobs.status();
  const RecoveredJob& job = (*jobs)[0];
  EXPECT_EQ(job.record.state, JobState::kRunning);
  EXPECT_EQ(job.record.start_time, absl::FromUnixSeconds(1001));
  EXPECT_EQ(job.stored_tiles, (std::vector<int32_t>{0, 5}));
  EXPECT_EQ(job.record.tiles_done, 2);
  EXPECT_EQ(job.record.rays.primary_rays, 20u);
  EXPECT_EQ(job.record.worker_tiles, (std::map<std::string, int64_t>{{"w-1", 1}, {"w-2", 1}}));
  std::vector<std::string> read;
  ASSERT_TRUE(store
                  ->ReadTiles(number,
                              [&](const TileRect& rect, std::string_view pixels) {
                                read.push_back(absl::StrCat(rect.y0, ":", std::string(pixels)));
                                return absl::OkStatus();
                              })
                  .ok());
  EXPECT_EQ(read, (std::vector<std::string>{"0:AAAA", "16:BBBB"}));
}

TEST_F(JobStoreTest, FinishedJobsKeepTheirCountsAndLoseLeftoverTiles) {
  uint64_t number = 0;
  {
    auto store = Open();
    number = *store->InsertJob(Job("job-a"));
    const std::vector<StoredTile> tiles = {{0, {0, 0, 16, 16}, "w-1", {}, "AAAA"}};
    ASSERT_TRUE(store->PutTiles(number, tiles).ok());
    JobRecord done = Job("job-a");
    done.number = number;
    done.state = JobState::kCompleted;
    done.tiles_done = 8;
    done.worker_tiles = {{"w-1", 8}};
    done.image_path = "/data/images/job-a.png";
    done.image_size_bytes = 99;
    ASSERT_TRUE(store->UpdateJob(done).ok());
  }
  {
    auto store = Open();
    absl::StatusOr<std::vector<RecoveredJob>> jobs = store->LoadJobs();
    ASSERT_TRUE(jobs.ok());
    const RecoveredJob& job = (*jobs)[0];
    EXPECT_EQ(job.record.state, JobState::kCompleted);
    EXPECT_EQ(job.record.tiles_done, 8);
    EXPECT_EQ(job.record.image_path, "/data/images/job-a.png");
    EXPECT_EQ(job.record.image_size_bytes, 99);
    EXPECT_TRUE(job.stored_tiles.empty());
  }
  // The load dropped the finished job's leftover tile.
  auto store = Open();
  int rows = 0;
  ASSERT_TRUE(store
                  ->ReadTiles(number,
                              [&](const TileRect&, std::string_view) {
                                ++rows;
                                return absl::OkStatus();
                              })
                  .ok());
  EXPECT_EQ(rows, 0);
}

TEST_F(JobStoreTest, ARequestIdIsUniquePerOwner) {
  auto store = Open();
  ASSERT_TRUE(store->InsertJob(Job("job-a", "ann", "r1")).ok());
  absl::StatusOr<uint64_t> again = store->InsertJob(Job("job-b", "ann", "r1"));
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_NE(again.status().message().find("request_id"), std::string::npos);
  EXPECT_TRUE(store->InsertJob(Job("job-c", "bob", "r1")).ok());
  EXPECT_TRUE(store->InsertJob(Job("job-d", "ann", "")).ok());
  EXPECT_TRUE(store->InsertJob(Job("job-e", "ann", "")).ok());
  EXPECT_EQ((*store->LoadJobs())[0].record.request_id, "r1");
}

TEST_F(JobStoreTest, WorkerNumbersAndUploadOwnersPersist) {
  {
    auto store = Open();
    EXPECT_EQ(*store->NextWorkerNumber(), 1u);
    EXPECT_EQ(*store->NextWorkerNumber(), 2u);
    ASSERT_TRUE(store->AddBlobUser(std::string(64, 'c'), "ann").ok());
    ASSERT_TRUE(store->AddBlobUser(std::string(64, 'c'), "ann").ok());
  }
  auto store = Open();
  EXPECT_EQ(*store->NextWorkerNumber(), 3u);
  auto users = store->LoadBlobUsers();
  ASSERT_TRUE(users.ok());
  ASSERT_EQ(users->size(), 1u);
  EXPECT_EQ((*users)[0].second, "ann");
}

// kNone (a coordinator's own temporary folder): commits and reads work as in the other modes, a
// write that fails leaves nothing of itself (the journal, in memory, still rolls it back), and no
// write-ahead log is written beside the store; the default mode writes one.
TEST_F(JobStoreTest, AStoreThatNeedNotSurviveTheProcessWritesNoLogAndStillRollsBack) {
  const fs::path file = dir_ / "jobs.db";
  {
    absl::StatusOr<std::unique_ptr<JobStore>> store = OpenSqliteJobStore(file, StoreSync::kNone);
    ASSERT_TRUE(store.ok()) << store.status();
    const uint64_t number = *(*store)->InsertJob(Job("job-a"));
    RenderStats rays;
    rays.primary_rays = 3;
    const std::vector<StoredTile> tiles = {{0, {0, 0, 16, 16}, "w-1", rays, "AAAA"}};
    ASSERT_TRUE((*store)->PutTiles(number, tiles).ok());
    EXPECT_FALSE(fs::exists(dir_ / "jobs.db-wal"));
    // A second job with the same owner and request id is refused: nothing of it may remain.
    ASSERT_TRUE((*store)->InsertJob(Job("job-b", "ann", "request-1")).ok());
    EXPECT_FALSE((*store)->InsertJob(Job("job-c", "ann", "request-1")).ok());
    absl::StatusOr<std::vector<RecoveredJob>> jobs = (*store)->LoadJobs();
    ASSERT_TRUE(jobs.ok()) << jobs.status();
    ASSERT_EQ(jobs->size(), 2u);
    EXPECT_EQ((*jobs)[0].record.id, "job-a");
    EXPECT_EQ((*jobs)[0].stored_tiles, (std::vector<int32_t>{0}));
    EXPECT_EQ((*jobs)[1].record.id, "job-b");
  }
  fs::remove_all(dir_);
  fs::create_directories(dir_);
  auto store = Open();  // StoreSync::kNormal.
  ASSERT_TRUE(store->InsertJob(Job("job-a")).ok());
  EXPECT_TRUE(fs::exists(dir_ / "jobs.db-wal"));
}

TEST_F(JobStoreTest, AFileThatIsNotAStoreIsRefusedByName) {
  std::ofstream(dir_ / "jobs.db") << "this is not a database, it is a text file of some length";
  absl::StatusOr<std::unique_ptr<JobStore>> store = OpenSqliteJobStore(dir_ / "jobs.db");
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(store.status().message().find((dir_ / "jobs.db").string()), std::string::npos)
      << store.status();
}

}  // namespace
}  // namespace tilecast::server
