#include "client/retry.h"

#include <algorithm>
#include <random>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/wire/wire.h"

namespace tilecast::client {

bool IsRetryable(const absl::Status& status) {
  return status.code() == absl::StatusCode::kUnavailable &&
         wire::ErrorReason(status) != wire::kReasonDraining;
}

Backoff::Backoff(const RetryPolicy& policy, absl::Time deadline, uint64_t seed)
    : policy_(policy), deadline_(deadline), random_(seed), nominal_(policy.first_delay) {}

std::optional<absl::Duration> Backoff::Next(absl::Time now) {
  if (outage_start_ == absl::InfiniteFuture()) outage_start_ = now;
  const absl::Duration nominal = nominal_;
  nominal_ = std::min(nominal_ * 2, policy_.max_delay);
  std::uniform_real_distribution<double> half_to_one(0.5, 1.0);
  const absl::Duration delay = nominal * half_to_one(random_);
  // The next attempt must start within the outage's budget and before the call's deadline, or
  // there is no point waiting for it.
  const absl::Time give_up = std::min(outage_start_ + policy_.timeout, deadline_);
  if (now + delay >= give_up) return std::nullopt;
  ++attempts_;
  return delay;
}

void Backoff::Reset() {
  nominal_ = policy_.first_delay;
  outage_start_ = absl::InfiniteFuture();
  attempts_ = 0;
}

uint64_t RandomSeed() {
  std::random_device device;  // getrandom(2) on Linux.
  return (uint64_t(device()) << 32) ^ uint64_t(device());
}

std::string NewRequestId() {
  std::random_device device;
  std::string id;
  for (int i = 0; i < 4; ++i) absl::StrAppendFormat(&id, "%08x", uint32_t(device()));
  return id;
}

absl::Status RunWithRetries(const RetryPolicy& policy, absl::Time deadline, const RetryHooks& hooks,
                            const std::function<absl::Status(Backoff* backoff)>& attempt) {
  Backoff backoff(policy, deadline, RandomSeed());
  while (true) {
    absl::Status status = attempt(&backoff);
    if (status.ok() || !IsRetryable(status)) return status;
    const absl::Time now = hooks.now();
    std::optional<absl::Duration> delay = backoff.Next(now);
    if (!delay) {
      if (backoff.attempts() == 0 && policy.timeout <= absl::ZeroDuration()) return status;
      // Keep the code (UNAVAILABLE) and the last message, which names the coordinator.
      return absl::Status(
          status.code(),
          absl::StrFormat("%s (gave up after %d retries over %.1f s)", status.message(),
                          backoff.attempts(), absl::ToDoubleSeconds(now - backoff.outage_start())));
    }
    if (hooks.on_retry) hooks.on_retry(status, *delay);
    hooks.sleep(*delay);
  }
}

}  // namespace tilecast::client
