#include "server/tile_trace.h"

#include <cerrno>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace tilecast::server {
namespace {

// Microseconds since the Unix epoch; 0 for a time that never came (InfinitePast).
int64_t UnixMicros(absl::Time t) { return t == absl::InfinitePast() ? 0 : absl::ToUnixMicros(t); }

}  // namespace

absl::StatusOr<std::unique_ptr<TileTrace>> TileTrace::Open(const std::filesystem::path& path) {
  std::FILE* file = std::fopen(path.c_str(), "a");
  if (file == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("--tile-trace ", path.string(), ": cannot open: ", std::strerror(errno)));
  }
  return std::unique_ptr<TileTrace>(new TileTrace(file));
}

TileTrace::~TileTrace() {
  MutexLock lock(&mu_);
  std::fclose(file_);
}

void TileTrace::WriteLine(const std::string& line) {
  MutexLock lock(&mu_);
  std::fwrite(line.data(), 1, line.size(), file_);
}

// Job and worker ids are coordinator-made ("job-...", "w-3"): nothing in them needs escaping.
// absl::StrFormat returns "" when the arguments do not match the format, and this build does
// not check that at compile time: tests/service/tile_trace_test.cpp reads every field back.
void TileTrace::RecordTile(const Tile& t) {
  WriteLine(absl::StrFormat(
      "{\"event\":\"tile\",\"job\":\"%s\",\"tile\":%d,\"x0\":%d,\"y0\":%d,\"x1\":%d,\"y1\":%d,"
      "\"worker\":\"%s\",\"assigned_us\":%d,\"accepted_us\":%d,\"render_us\":%d,\"bytes\":%d}\n",
      t.job_id, t.index, t.rect.x0, t.rect.y0, t.rect.x1, t.rect.y1, t.worker_id,
      UnixMicros(t.assigned), UnixMicros(t.accepted), t.render_micros, t.bytes));
}

void TileTrace::RecordJobEnd(const Job& j) {
  WriteLine(absl::StrFormat(
      "{\"event\":\"job\",\"job\":\"%s\",\"state\":\"%s\",\"created_us\":%d,\"started_us\":%d,"
      "\"ended_us\":%d,\"tiles_total\":%d,\"tiles_done\":%d,\"width\":%d,\"height\":%d,"
      "\"tile_size\":%d}\n",
      j.job_id, j.state, UnixMicros(j.created), UnixMicros(j.started), UnixMicros(j.ended),
      j.tiles_total, j.tiles_done, j.width, j.height, j.tile_size));
  MutexLock lock(&mu_);
  std::fflush(file_);
}

}  // namespace tilecast::server
