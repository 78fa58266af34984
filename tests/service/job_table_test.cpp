#include "server/job_table.h"

#include <gtest/gtest.h>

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
  EXPECT_EQ(a.id, "job-000001");
  EXPECT_EQ(b.id, "job-000002");
  EXPECT_EQ(table.Find("job-000002"), &b);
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
  auto list = table.NewestFirst();
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0], &b);
}

}  // namespace
}  // namespace tilecast::server
