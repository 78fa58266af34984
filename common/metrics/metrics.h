// The Prometheus edge of the coordinator and the worker (docs/operations.md, "Metrics"). Each
// service keeps plain counters under its own locks, as it did for its stats messages; a scrape
// takes a snapshot of them and turns it into metric families here, so no hot path touches
// prometheus-cpp and the metrics never disagree with the stats the RPCs report.
//
//   MetricFamilies families;
//   families.Counter("tilecast_tiles_completed_total", "Tiles ...", stats.tiles_completed());
//   TILECAST_ASSIGN_OR_RETURN(auto endpoint, MetricsEndpoint::Start("0.0.0.0:9100",
//       "--metrics-listen", [this] { return Collect(); }));
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/metrics/histogram.h"
#include "prometheus/metric_family.h"

namespace tilecast::metrics {

// Builds the families of one scrape from values already read. Names follow Prometheus's
// conventions: a `tilecast_` prefix, the unit in the name, counters ending in `_total`.
class MetricFamilies {
 public:
  void Counter(std::string name, std::string help, double value);
  void Gauge(std::string name, std::string help, double value);
  // One series per (label value, value) pair; no pairs, no series (the family is still listed).
  void LabelledGauge(std::string name, std::string help, const std::string& label,
                     const std::vector<std::pair<std::string, double>>& values);
  void Histogram(std::string name, std::string help, const HistogramCounts& counts);

  std::vector<prometheus::MetricFamily> Take() { return std::move(families_); }

 private:
  std::vector<prometheus::MetricFamily> families_;
};

// Serves GET /metrics over plain HTTP/1.1 (the Prometheus text format, from prometheus-cpp's
// TextSerializer) with what `collect` returns, called on the endpoint's own thread, once per
// scrape. Scrapes are answered one at a time, each connection bounded by a few seconds.
//
// Not prometheus-cpp's Exposer: its civetweb runs handlers on threads with 100 KiB stacks that
// glibc also carves the static thread-local storage of every loaded library out of; in the
// coordinator that is 68 KiB (64 of them libopenblas's, loaded through OpenImageIO and GDAL), and
// the first scrape overflowed the rest. This thread has the default stack.
class MetricsEndpoint {
 public:
  using Collect = std::function<std::vector<prometheus::MetricFamily>()>;

  // `listen` is HOST:PORT (an IPv6 host in brackets); port 0 picks a free port (see port()).
  // Errors name `flag`: INVALID_ARGUMENT for a malformed address or a host that does not
  // resolve, UNAVAILABLE when it cannot be bound (in use, not an address of this machine), with
  // the system's reason.
  static absl::StatusOr<std::unique_ptr<MetricsEndpoint>> Start(const std::string& listen,
                                                                const std::string& flag,
                                                                Collect collect);
  // Stops serving: when it returns, no scrape is in progress and `collect` is not called again.
  // It waits for a scrape in progress, so the caller must not hold a lock that `collect` takes.
  ~MetricsEndpoint();
  MetricsEndpoint(const MetricsEndpoint&) = delete;
  MetricsEndpoint& operator=(const MetricsEndpoint&) = delete;

  int port() const { return port_; }

 private:
  explicit MetricsEndpoint(Collect collect) : collect_(std::move(collect)) {}
  void ServeLoop();
  void Answer(int connection);

  const Collect collect_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // An eventfd the destructor writes to end ServeLoop.
  int port_ = 0;
  std::thread thread_;
};

}  // namespace tilecast::metrics
