// The client's retry policy for a coordinator that is briefly gone (killed and restarted, a
// network blip): which statuses are worth another attempt, and the back-off between attempts.
// No gRPC and no clock of its own, so it is unit tested without a network or sleeping
// (tests/service/retry_test.cpp).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <random>
#include <string>

#include "absl/status/status.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace tilecast::client {

struct RetryPolicy {
  // The nominal delay starts here and doubles per failed attempt up to `max_delay`; each actual
  // delay is drawn uniformly from [nominal / 2, nominal] so that clients broken off by the same
  // restart do not all come back in the same millisecond.
  absl::Duration first_delay = absl::Milliseconds(100);
  absl::Duration max_delay = absl::Seconds(2);
  // How long one outage may last before the call gives up (`--retry-timeout`); zero: no retries.
  absl::Duration timeout = absl::Seconds(60);
};

// Whether another attempt may succeed where this one failed. Only UNAVAILABLE is, which is what
// gRPC reports for every transport failure ("Socket closed", "failed to connect to all
// addresses", connection refused or reset). Not retried:
// - UNAVAILABLE with the DRAINING reason: the coordinator is shutting down on purpose and takes
//   no new work; waiting for it would stall the caller for its whole drain (submit elsewhere).
// - RESOURCE_EXHAUSTED: the same code covers limits that never change for this request (image
//   pixels, bundle size) and the queue limit; the caller cannot tell them apart, and a full
//   queue is the operator's signal to the user, so the CLI reports it at once.
// - DEADLINE_EXCEEDED: the call's own deadline passed, which is the budget the user gave.
// - Every other code (INVALID_ARGUMENT, NOT_FOUND, FAILED_PRECONDITION, PERMISSION_DENIED,
//   UNAUTHENTICATED, ...): the same request would get the same answer.
bool IsRetryable(const absl::Status& status);

// The back-off of one call: Next() says how long to wait before the next attempt, or nullopt
// when that attempt could not start before the deadline (the outage began `policy.timeout` ago,
// or the call's own `deadline` comes first). Reset() after progress (a message received) starts
// a new outage with the first delay again.
class Backoff {
 public:
  Backoff(const RetryPolicy& policy, absl::Time deadline, uint64_t seed);
  std::optional<absl::Duration> Next(absl::Time now);
  void Reset();
  int attempts() const { return attempts_; }  // Retries granted since the last Reset().
  // When the current outage began (InfiniteFuture before the first failure).
  absl::Time outage_start() const { return outage_start_; }

 private:
  RetryPolicy policy_;
  absl::Time deadline_;
  std::mt19937_64 random_;
  absl::Duration nominal_;
  absl::Time outage_start_ = absl::InfiniteFuture();
  int attempts_ = 0;
};

// A seed from the system's random source (jitter and request ids must differ between processes).
uint64_t RandomSeed();
// 32 lowercase hex characters from the system's random source: SubmitJobRequest.request_id.
std::string NewRequestId();

struct RetryHooks {
  // Told before each wait: the status that failed and how long the wait is (the CLI prints it).
  std::function<void(const absl::Status&, absl::Duration)> on_retry;
  std::function<absl::Time()> now = [] { return absl::Now(); };
  std::function<void(absl::Duration)> sleep = [](absl::Duration d) { absl::SleepFor(d); };
};

// Runs `attempt` until it returns OK, a status that is not retryable, or the back-off gives up;
// then the result of the last attempt. Giving up keeps the last status's code and says how many
// attempts were made over how long. `attempt` may call backoff->Reset() when it made progress
// (a stream that delivered messages before it broke).
absl::Status RunWithRetries(const RetryPolicy& policy, absl::Time deadline, const RetryHooks& hooks,
                            const std::function<absl::Status(Backoff* backoff)>& attempt);

}  // namespace tilecast::client
