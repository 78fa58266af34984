// The client's retry policy (client/retry.h) with a fake clock: which statuses are retried, the
// jittered doubling back-off, the per-outage budget and the call deadline, and what the caller
// sees when the budget runs out. No network, no sleeping.
#include "client/retry.h"

#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/wire/wire.h"

namespace tilecast::client {
namespace {

const absl::Time kStart = absl::FromUnixSeconds(1'000'000);

TEST(IsRetryableTest, OnlyUnavailableWithoutTheDrainingReason) {
  EXPECT_TRUE(IsRetryable(absl::UnavailableError("Socket closed")));
  EXPECT_TRUE(IsRetryable(absl::UnavailableError("failed to connect to all addresses")));
  EXPECT_FALSE(IsRetryable(
      wire::WithReason(absl::UnavailableError("coordinator is draining"), wire::kReasonDraining)));
  // A reason other than DRAINING does not make a transport failure permanent.
  EXPECT_TRUE(IsRetryable(wire::WithReason(absl::UnavailableError("x"), "SOMETHING_ELSE")));
  for (const absl::Status& s :
       {absl::OkStatus(), absl::InvalidArgumentError("a"), absl::NotFoundError("a"),
        absl::FailedPreconditionError("a"), absl::PermissionDeniedError("a"),
        absl::UnauthenticatedError("a"), absl::ResourceExhaustedError("retry later"),
        absl::DeadlineExceededError("a"), absl::InternalError("a"), absl::DataLossError("a")}) {
    EXPECT_FALSE(IsRetryable(s)) << s;
  }
}

TEST(BackoffTest, DelaysDoubleToTheCapWithJitterInTheUpperHalf) {
  RetryPolicy policy;
  policy.timeout = absl::Hours(1);
  Backoff backoff(policy, absl::InfiniteFuture(), /*seed=*/7);
  const std::vector<int> nominal_ms{100, 200, 400, 800, 1600, 2000, 2000, 2000};
  absl::Time now = kStart;
  std::set<int64_t> distinct;
  for (int nominal : nominal_ms) {
    std::optional<absl::Duration> d = backoff.Next(now);
    ASSERT_TRUE(d.has_value());
    EXPECT_GE(*d, absl::Milliseconds(nominal) / 2) << nominal;
    EXPECT_LE(*d, absl::Milliseconds(nominal)) << nominal;
    distinct.insert(absl::ToInt64Microseconds(*d));
    now += *d;
  }
  EXPECT_GT(distinct.size(), 4u) << "the jitter is not random";
  EXPECT_EQ(backoff.attempts(), int(nominal_ms.size()));
}

TEST(BackoffTest, GivesUpWhenTheNextAttemptWouldStartAfterTheOutageBudget) {
  RetryPolicy policy;
  policy.timeout = absl::Seconds(3);
  Backoff backoff(policy, absl::InfiniteFuture(), 1);
  absl::Time now = kStart;
  int granted = 0;
  while (std::optional<absl::Duration> d = backoff.Next(now)) {
    now += *d;
    ASSERT_LT(++granted, 100);
  }
  EXPECT_LT(now, kStart + absl::Seconds(3));
  EXPECT_GE(granted, 4);  // 0.05+0.1+0.2+0.4 s at the least before the 2 s cap.
  EXPECT_EQ(backoff.outage_start(), kStart);
}

TEST(BackoffTest, TheCallDeadlineWinsOverALongerBudget) {
  RetryPolicy policy;
  policy.timeout = absl::Hours(1);
  Backoff backoff(policy, kStart + absl::Milliseconds(120), 1);
  std::optional<absl::Duration> first = backoff.Next(kStart);
  ASSERT_TRUE(first.has_value());                           // <= 100 ms: before the deadline.
  EXPECT_FALSE(backoff.Next(kStart + *first).has_value());  // >= 100 ms more: past it.
}

TEST(BackoffTest, ResetStartsANewOutageWithTheFirstDelay) {
  RetryPolicy policy;
  policy.timeout = absl::Seconds(2);
  Backoff backoff(policy, absl::InfiniteFuture(), 3);
  absl::Time now = kStart;
  for (int i = 0; i < 4; ++i) now += backoff.Next(now).value();
  backoff.Reset();
  EXPECT_EQ(backoff.attempts(), 0);
  EXPECT_EQ(backoff.outage_start(), absl::InfiniteFuture());
  // Long after the first outage's budget: a new outage has its own.
  now += absl::Minutes(5);
  std::optional<absl::Duration> d = backoff.Next(now);
  ASSERT_TRUE(d.has_value());
  EXPECT_LE(*d, policy.first_delay);
  EXPECT_EQ(backoff.outage_start(), now);
}

// A fake clock that the sleeps advance.
struct FakeClock {
  absl::Time now = kStart;
  std::vector<std::pair<std::string, absl::Duration>> retries;
  RetryHooks Hooks() {
    RetryHooks hooks;
    hooks.now = [this] { return now; };
    hooks.sleep = [this](absl::Duration d) { now += d; };
    hooks.on_retry = [this](const absl::Status& s, absl::Duration d) {
      retries.emplace_back(std::string(s.message()), d);
    };
    return hooks;
  }
};

TEST(RunWithRetriesTest, RetriesUnavailableUntilItSucceeds) {
  FakeClock clock;
  int calls = 0;
  absl::Status s = RunWithRetries(
      RetryPolicy{}, absl::InfiniteFuture(), clock.Hooks(), [&](Backoff*) -> absl::Status {
        return ++calls < 4 ? absl::UnavailableError("Socket closed") : absl::OkStatus();
      });
  EXPECT_TRUE(s.ok()) << s;
  EXPECT_EQ(calls, 4);
  ASSERT_EQ(clock.retries.size(), 3u);
  EXPECT_EQ(clock.retries[0].first, "Socket closed");
  EXPECT_LE(clock.retries[0].second, absl::Milliseconds(100));
}

TEST(RunWithRetriesTest, APermanentErrorIsReturnedAtOnceUnchanged) {
  for (const absl::Status& permanent :
       {absl::InvalidArgumentError("width: 0 is not positive"),
        absl::ResourceExhaustedError("jobs: 64 queued or running jobs is the limit; retry later"),
        wire::WithReason(absl::UnavailableError("coordinator is draining"),
                         wire::kReasonDraining)}) {
    FakeClock clock;
    int calls = 0;
    absl::Status s =
        RunWithRetries(RetryPolicy{}, absl::InfiniteFuture(), clock.Hooks(), [&](Backoff*) {
          ++calls;
          return permanent;
        });
    EXPECT_EQ(s, permanent);
    EXPECT_EQ(calls, 1) << permanent;
    EXPECT_TRUE(clock.retries.empty());
    EXPECT_EQ(clock.now, kStart);
  }
}

TEST(RunWithRetriesTest, GivingUpKeepsTheCodeAndTheLastMessageAndSaysHowLong) {
  FakeClock clock;
  RetryPolicy policy;
  policy.timeout = absl::Seconds(5);
  int calls = 0;
  absl::Status s = RunWithRetries(policy, absl::InfiniteFuture(), clock.Hooks(), [&](Backoff*) {
    return absl::UnavailableError(
        absl::StrCat("coordinator 127.0.0.1:7070 unreachable: attempt ", ++calls));
  });
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable);
  EXPECT_TRUE(absl::StrContains(s.message(), "coordinator 127.0.0.1:7070 unreachable")) << s;
  EXPECT_TRUE(absl::StrContains(s.message(), absl::StrCat("attempt ", calls))) << s;
  EXPECT_TRUE(
      absl::StrContains(s.message(), absl::StrCat("gave up after ", calls - 1, " retries over ")))
      << s;
  EXPECT_LT(clock.now, kStart + absl::Seconds(5));
  EXPECT_GE(clock.now, kStart + absl::Seconds(2));
  EXPECT_EQ(int(clock.retries.size()), calls - 1);
}

TEST(RunWithRetriesTest, ZeroTimeoutMeansOneAttempt) {
  FakeClock clock;
  RetryPolicy policy;
  policy.timeout = absl::ZeroDuration();
  int calls = 0;
  const absl::Status unavailable = absl::UnavailableError("Socket closed");
  absl::Status s = RunWithRetries(policy, absl::InfiniteFuture(), clock.Hooks(), [&](Backoff*) {
    ++calls;
    return unavailable;
  });
  EXPECT_EQ(s, unavailable);
  EXPECT_EQ(calls, 1);
}

TEST(RunWithRetriesTest, ProgressResetsTheOutageSoALongCallKeepsRidingThrough) {
  // A watch that gets messages for a while after each break: every outage is short, so the
  // whole call outlives the per-outage budget many times over.
  FakeClock clock;
  RetryPolicy policy;
  policy.timeout = absl::Seconds(1);
  int calls = 0;
  absl::Status s =
      RunWithRetries(policy, absl::InfiniteFuture(), clock.Hooks(), [&](Backoff* backoff) {
        if (++calls == 20) return absl::OkStatus();
        if (calls % 2 == 0) {
          clock.now += absl::Seconds(10);  // Streamed progress for 10 s, then broke.
          backoff->Reset();
        }
        return absl::UnavailableError("Socket closed");
      });
  EXPECT_TRUE(s.ok()) << s;
  EXPECT_EQ(calls, 20);
  EXPECT_GT(clock.now, kStart + absl::Seconds(90));
}

TEST(RequestIdTest, ThirtyTwoHexCharactersThatDifferEachTime) {
  std::set<std::string> ids;
  for (int i = 0; i < 100; ++i) {
    const std::string id = NewRequestId();
    ASSERT_EQ(id.size(), 32u) << id;
    for (char c : id) EXPECT_TRUE(absl::ascii_isxdigit(c)) << id;
    ids.insert(id);
  }
  EXPECT_EQ(ids.size(), 100u);
}

}  // namespace
}  // namespace tilecast::client
