// Histogram counts kept by a service under its own lock and read at scrape time
// (common/metrics/metrics.h turns them into a Prometheus histogram). No prometheus-cpp here, so
// the services' internal headers can hold one without pulling the HTTP library in.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace tilecast::metrics {

// Upper bounds, in seconds, for latencies from 1 ms to 60 s (1-2.5-5 steps): a tile of a
// trivial scene takes about a millisecond, a heavy one up to the tile lease.
std::span<const double> LatencyBucketsSeconds();

// Observations counted into buckets with fixed upper bounds. Not thread-safe: the owner guards it
// with its own lock (one Observe is a short search over the bounds, cheap enough for a hot path).
class HistogramCounts {
 public:
  explicit HistogramCounts(std::span<const double> upper_bounds);

  void Observe(double value);
  std::span<const double> upper_bounds() const { return upper_bounds_; }
  // Observations at or below each upper bound, in the order of upper_bounds() (Prometheus's
  // cumulative `le` buckets; the +Inf bucket is count()).
  std::vector<uint64_t> CumulativeCounts() const;
  uint64_t count() const { return count_; }
  double sum() const { return sum_; }

 private:
  std::vector<double> upper_bounds_;
  // Observations per bucket (not cumulative); one more than the bounds, for those above all.
  std::vector<uint64_t> bucket_counts_;
  uint64_t count_ = 0;
  double sum_ = 0;
};

}  // namespace tilecast::metrics
