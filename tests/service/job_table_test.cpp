#include "server/job_table.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <map>
#include <set>
#include <vector>

namespace tilecast::server {
namespace {

const absl::Time kT0 = absl::FromUnixSeconds(1000);

TEST(JobLifeCycle, AllowedEdges) {
  using S = JobState;
  EXPECT_TRUE(CheckTransition(S::kQueued, S::kRunning).ok());
  EXPECT_TRUE(CheckTransition(S::kQueued, S::kCancelled).ok());
  EXPECT_TRUE(CheckTransition(S::kQueued, S::kFailed).ok());
  EXPECT_TRUE(CheckTransition(S::kRunning, S::kCompleted).ok());
  EXPECT_TRUE(CheckTransition(S::kRunning, S::kCancelled).ok());
  EXPECT_TRUE(CheckTransition(S::kRunning, S::kFailed).ok());
  EXPECT_EQ(CheckTransition(S::kQueued, S::kCompleted).code(),
            absl::StatusCode::kFailedPrecondition);
  for (S terminal : {S::kCompleted, S::kFailed, S::kCancelled}) {
    EXPECT_TRUE(IsTerminal(terminal));
    for (S to : {S::kQueued, S::kRunning, S::kCompleted, S::kFailed, S::kCancelled}) {
      EXPECT_EQ(CheckTransition(terminal, to).code(), absl::StatusCode::kFailedPrecondition);
    }
  }
}

TEST(JobTable, CreateFindTransition) {
  JobTable table;
  JobRecord& a = table.Create(JobSpec{}, 12, kT0);
  JobRecord& b = table.Create(JobSpec{}, 3, kT0 + absl::Seconds(1));
  EXPECT_THAT(a.id, ::testing::MatchesRegex("job-[0-9a-f]{32}"));
  EXPECT_THAT(b.id, ::testing::MatchesRegex("job-[0-9a-f]{32}"));
  EXPECT_NE(a.id, b.id);
  EXPECT_EQ(table.Find(b.id), &b);
  EXPECT_EQ(table.Find("job-9"), nullptr);
  EXPECT_EQ(a.state, JobState::kQueued);
  EXPECT_EQ(table.CountUnfinished(), 2);

  ASSERT_TRUE(table.Transition(a, JobState::kRunning, kT0 + absl::Seconds(2)).ok());
  EXPECT_EQ(a.start_time, kT0 + absl::Seconds(2));
  ASSERT_TRUE(table.Transition(a, JobState::kCompleted, kT0 + absl::Seconds(5)).ok());
  EXPECT_EQ(a.end_time, kT0 + absl::Seconds(5));
  absl::Status again = table.Transition(a, JobState::kCancelled, kT0 + absl::Seconds(6));
  EXPECT_EQ(again.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(again.message().find("COMPLETED"), std::string::npos);
  EXPECT_EQ(a.state, JobState::kCompleted);

  ASSERT_TRUE(table.Transition(b, JobState::kFailed, kT0 + absl::Seconds(7), "bad mesh").ok());
  EXPECT_EQ(b.error, "bad mesh");
  EXPECT_EQ(b.start_time, b.end_time);
  EXPECT_EQ(table.CountUnfinished(), 0);
  std::vector<const JobRecord*> list;
  table.VisitNewestFirst(UINT64_MAX, [&](const JobRecord& job) {
    list.push_back(&job);
    return true;
  });
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0], &b);
  // A page starts below a number, and the visit stops when asked.
  list.clear();
  table.VisitNewestFirst(b.number, [&](const JobRecord& job) {
    list.push_back(&job);
    return false;
  });
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0], &a);
}

// The tilecast_jobs metric: every state listed, 0 included, and each job in its current one.
TEST(JobTable, CountByStateListsEveryState) {
  JobTable table;
  using Counts = std::map<JobState, int64_t>;
  EXPECT_EQ(table.CountByState(), (Counts{{JobState::kQueued, 0},
                                          {JobState::kRunning, 0},
                                          {JobState::kCompleted, 0},
                                          {JobState::kFailed, 0},
                                          {JobState::kCancelled, 0}}));
  JobRecord& a = table.Create(JobSpec{}, 1, kT0);
  table.Create(JobSpec{}, 1, kT0);
  JobRecord& c = table.Create(JobSpec{}, 1, kT0);
  ASSERT_TRUE(table.Transition(a, JobState::kRunning, kT0).ok());
  ASSERT_TRUE(table.Transition(c, JobState::kCancelled, kT0).ok());
  EXPECT_EQ(table.CountByState(), (Counts{{JobState::kQueued, 1},
                                          {JobState::kRunning, 1},
                                          {JobState::kCompleted, 0},
                                          {JobState::kFailed, 0},
                                          {JobState::kCancelled, 1}}));
  table.Erase(c.number);  // Retention: gone from the count too.
  EXPECT_EQ(table.CountByState().at(JobState::kCancelled), 0);
}

// Ids are 128 random bits: no two of many are alike and none follows from the previous one.
TEST(JobTable, IdsAreRandomHexAndDistinct) {
  JobTable table;
  std::set<std::string> ids;
  std::set<char> first_digits;
  for (int i = 0; i < 2000; ++i) {
    const std::string id = table.Create(JobSpec{}, 1, kT0).id;
    ASSERT_THAT(id, ::testing::MatchesRegex("job-[0-9a-f]{32}"));
    ids.insert(id);
    first_digits.insert(id[4]);
  }
  EXPECT_EQ(ids.size(), 2000u);
  EXPECT_EQ(first_digits.size(), 16u);  // Sequential ids would all start with '0'.
}

}  // namespace
}  // namespace tilecast::server
