// The coordinator's tile trace (--tile-trace FILE): one JSON object per line for every accepted
// tile and every job that ends, with the coordinator's own timestamps. It is what the load-test
// tool (bench/loadtest) reads for tile latency percentiles, time to first tile and the tail of a
// job, and what an operator reads to see which worker rendered what and how long it took.
// Lines are buffered and flushed when a job ends, so a job's lines are complete in the file
// before its WatchJob stream reports it terminal.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/sync/sync.h"
#include "common/types/image.h"

namespace tilecast::server {

class TileTrace {
 public:
  struct Tile {
    std::string_view job_id;
    int32_t index = 0;
    TileRect rect;
    std::string_view worker_id;
    absl::Time assigned;        // The accepted holder's assignment.
    absl::Time accepted;        // Result accepted and stored.
    int64_t render_micros = 0;  // As the worker reported it.
    int64_t bytes = 0;          // Pixel payload of the result.
  };
  struct Job {
    std::string_view job_id;
    std::string_view state;
    absl::Time created, started, ended;
    int64_t tiles_total = 0;
    int64_t tiles_done = 0;
    int width = 0, height = 0, tile_size = 0;
  };

  // Appends to `path` (created if missing). The error names the flag.
  static absl::StatusOr<std::unique_ptr<TileTrace>> Open(const std::filesystem::path& path);
  ~TileTrace();
  TileTrace(const TileTrace&) = delete;
  TileTrace& operator=(const TileTrace&) = delete;

  void RecordTile(const Tile& tile);
  void RecordJobEnd(const Job& job);  // Also flushes.

 private:
  explicit TileTrace(std::FILE* file) : file_(file) {}
  void WriteLine(const std::string& line);

  Mutex mu_;
  std::FILE* file_ ABSL_GUARDED_BY(mu_);
};

}  // namespace tilecast::server
