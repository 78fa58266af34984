#include "server/tile_trace.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace tilecast::server {
namespace {

std::vector<nlohmann::json> ReadLines(const std::filesystem::path& path) {
  std::vector<nlohmann::json> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

class TileTraceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("tilecast-trace-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST_F(TileTraceTest, EveryFieldOfTilesAndJobsReadsBack) {
  const absl::Time t0 = absl::FromUnixMicros(1'700'000'000'123'456);
  {
    auto trace = TileTrace::Open(dir_ / "trace.jsonl");
    ASSERT_TRUE(trace.ok()) << trace.status();
    (*trace)->RecordTile({.job_id = "job-1",
                          .index = 7,
                          .rect = {16, 32, 48, 40},
                          .worker_id = "w-3",
                          .assigned = t0,
                          .accepted = t0 + absl::Microseconds(2500),
                          .render_micros = 1900,
                          .bytes = 2048});
    (*trace)->RecordJobEnd({.job_id = "job-1",
                            .state = "COMPLETED",
                            .created = t0 - absl::Seconds(1),
                            .started = t0 - absl::Microseconds(10),
                            .ended = t0 + absl::Milliseconds(3),
                            .tiles_total = 12,
                            .tiles_done = 12,
                            .width = 100,
                            .height = 40,
                            .tile_size = 32});
    // Flushed by the job's end, before the trace is closed.
    const auto lines = ReadLines(dir_ / "trace.jsonl");
    ASSERT_EQ(lines.size(), 2u);
    const nlohmann::json& tile = lines[0];
    EXPECT_EQ(tile["event"], "tile");
    EXPECT_EQ(tile["job"], "job-1");
    EXPECT_EQ(tile["tile"], 7);
    EXPECT_EQ(tile["x0"], 16);
    EXPECT_EQ(tile["y0"], 32);
    EXPECT_EQ(tile["x1"], 48);
    EXPECT_EQ(tile["y1"], 40);
    EXPECT_EQ(tile["worker"], "w-3");
    EXPECT_EQ(tile["assigned_us"], 1'700'000'000'123'456);
    EXPECT_EQ(tile["accepted_us"], 1'700'000'000'125'956);
    EXPECT_EQ(tile["render_us"], 1900);
    EXPECT_EQ(tile["bytes"], 2048);
    const nlohmann::json& job = lines[1];
    EXPECT_EQ(job["event"], "job");
    EXPECT_EQ(job["state"], "COMPLETED");
    EXPECT_EQ(job["created_us"], 1'699'999'999'123'456);
    EXPECT_EQ(job["started_us"], 1'700'000'000'123'446);
    EXPECT_EQ(job["ended_us"], 1'700'000'000'126'456);
    EXPECT_EQ(job["tiles_total"], 12);
    EXPECT_EQ(job["tiles_done"], 12);
    EXPECT_EQ(job["width"], 100);
    EXPECT_EQ(job["height"], 40);
    EXPECT_EQ(job["tile_size"], 32);
  }
  // A second coordinator on the same file appends; a job that never started reads 0.
  auto again = TileTrace::Open(dir_ / "trace.jsonl");
  ASSERT_TRUE(again.ok());
  (*again)->RecordJobEnd({.job_id = "job-2", .state = "CANCELLED", .created = t0});
  const auto lines = ReadLines(dir_ / "trace.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[2]["state"], "CANCELLED");
  EXPECT_EQ(lines[2]["started_us"], 0);
}

TEST_F(TileTraceTest, AnUnopenableFileIsAnErrorNamingTheFlag) {
  auto trace = TileTrace::Open(dir_ / "no-such-folder" / "trace.jsonl");
  ASSERT_FALSE(trace.ok());
  EXPECT_EQ(trace.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(trace.status().message()), ::testing::HasSubstr("--tile-trace"));
  EXPECT_THAT(std::string(trace.status().message()), ::testing::HasSubstr("no-such-folder"));
}

}  // namespace
}  // namespace tilecast::server
