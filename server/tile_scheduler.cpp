#include "server/tile_scheduler.h"

#include <algorithm>
#include <cmath>
#include <tuple>

namespace tilecast::server {

int AutoTileSize(int width, int height, int64_t worker_threads) {
  // bench/results/loadtest.md, "Cost model" and "--default-tile auto".
  constexpr double kTilesPerThread = 8.0;
  const double pixels = double(width) * double(height);
  const double threads = double(std::max<int64_t>(worker_threads, 1));
  const double largest = std::sqrt(pixels / (kTilesPerThread * threads));
  return std::clamp(int(largest / 8.0) * 8, kSmallestAutoTile, kLargestAutoTile);
}

std::vector<TileRect> OrderTilesCenterOut(int width, int height, int tile_size) {
  std::vector<TileRect> tiles;
  if (width <= 0 || height <= 0 || tile_size <= 0) return tiles;
  for (int y = 0; y < height; y += tile_size) {
    for (int x = 0; x < width; x += tile_size) {
      tiles.push_back({x, y, std::min(x + tile_size, width), std::min(y + tile_size, height)});
    }
  }
  // Distances in doubled coordinates keep everything integral (no float ties).
  auto dist2 = [&](const TileRect& t) {
    const int64_t dx = int64_t(t.x0) + t.x1 - width;
    const int64_t dy = int64_t(t.y0) + t.y1 - height;
    return dx * dx + dy * dy;
  };
  std::stable_sort(tiles.begin(), tiles.end(),
                   [&](const TileRect& a, const TileRect& b) { return dist2(a) < dist2(b); });
  return tiles;
}

void TileScheduler::AddJob(JobNumber job, int priority, std::vector<TileRect> tiles,
                           std::span<const int32_t> already_done) {
  Job& j = jobs_[job];
  j.priority = priority;
  j.seq = next_seq_++;
  j.done.assign(tiles.size(), 0);
  for (int32_t tile : already_done) {
    if (tile < 0 || tile >= int32_t(tiles.size()) || j.done[size_t(tile)]) continue;
    j.done[size_t(tile)] = 1;
    ++j.done_count;
  }
  j.queued.assign(tiles.size(), 0);
  for (int32_t i = 0; i < int32_t(tiles.size()); ++i) {
    if (j.done[size_t(i)]) continue;
    j.pending.push_back(i);
    j.queued[size_t(i)] = 1;
  }
  j.started = j.done_count > 0;
  j.tiles = std::move(tiles);
}

void TileScheduler::SetPriority(JobNumber job, int priority) {
  auto it = jobs_.find(job);
  if (it != jobs_.end()) it->second.priority = priority;
}

std::vector<WorkerNumber> TileScheduler::RemoveJob(JobNumber job) {
  std::vector<WorkerNumber> holders;
  auto it = jobs_.find(job);
  if (it == jobs_.end()) return holders;
  for (const auto& [tile, out] : it->second.outstanding) {
    for (WorkerNumber w : out.holders) {
      auto wit = workers_.find(w);
      if (wit != workers_.end()) wit->second.leases.erase(TileRef{job, tile});
      if (std::find(holders.begin(), holders.end(), w) == holders.end()) holders.push_back(w);
    }
  }
  jobs_.erase(it);
  std::sort(holders.begin(), holders.end());
  return holders;
}

void TileScheduler::AddWorker(WorkerNumber worker, int threads, int max_in_flight, absl::Time now) {
  Worker& w = workers_[worker];
  w.threads = std::max(1, threads);
  w.max_in_flight = std::max(w.threads, max_in_flight);
  w.window = std::max(1, std::min({2 * w.threads, w.max_in_flight, options_.max_window}));
  w.last_seen = now;
  w.rate_start = now;
}

int64_t TileScheduler::RemoveWorker(WorkerNumber worker) {
  auto it = workers_.find(worker);
  if (it == workers_.end()) return 0;
  std::vector<TileRef> refs;
  refs.reserve(it->second.leases.size());
  for (const auto& [ref, lease] : it->second.leases) refs.push_back(ref);
  workers_.erase(it);
  // Requeue in a stable order (the map's order is not), so tests and runs are reproducible.
  std::sort(refs.begin(), refs.end(), [](const TileRef& a, const TileRef& b) {
    return std::tie(a.job, a.tile) > std::tie(b.job, b.tile);
  });
  int64_t requeued = 0;
  for (const TileRef& ref : refs) {
    auto jit = jobs_.find(ref.job);
    const bool was_queued = jit != jobs_.end() && jit->second.queued[ref.tile];
    Requeue(ref, worker);
    if (jit != jobs_.end() && !was_queued && jit->second.queued[ref.tile]) ++requeued;
  }
  return requeued;
}

void TileScheduler::SetDraining(WorkerNumber worker) {
  auto it = workers_.find(worker);
  if (it != workers_.end()) it->second.draining = true;
}

void TileScheduler::Touch(WorkerNumber worker, absl::Time now) {
  auto it = workers_.find(worker);
  if (it != workers_.end()) it->second.last_seen = std::max(it->second.last_seen, now);
}

TileScheduler::Job* TileScheduler::PickJob(const Worker& w, JobNumber* best_number) {
  Job* best = nullptr;
  for (auto& [number, job] : jobs_) {
    while (!job.pending.empty() && job.done[job.pending.front()]) {
      job.queued[job.pending.front()] = 0;
      job.pending.pop_front();
    }
    if (job.pending.empty() || w.blocklist.contains(number)) continue;
    if (best == nullptr ||
        std::make_tuple(-job.priority, job.outstanding.size(), job.seq) <
            std::make_tuple(-best->priority, best->outstanding.size(), best->seq)) {
      best = &job;
      *best_number = number;
    }
  }
  return best;
}

bool TileScheduler::PickDuplicate(WorkerNumber worker, const Worker& w, TileRef* ref) {
  if (options_.max_copies < 2) return false;
  // Highest-priority, oldest job first; within it the most recently assigned tile.
  std::vector<std::pair<JobNumber, const Job*>> order;
  for (const auto& [number, job] : jobs_) order.emplace_back(number, &job);
  std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
    return std::tie(b.second->priority, a.second->seq) <
           std::tie(a.second->priority, b.second->seq);
  });
  for (const auto& [number, job] : order) {
    if (w.blocklist.contains(number)) continue;
    uint64_t best_seq = 0;
    int32_t best_tile = 0;
    for (const auto& [tile, out] : job->outstanding) {
      if (int(out.holders.size()) >= options_.max_copies) continue;
      if (w.leases.contains(TileRef{number, tile})) continue;
      if (out.last_assign_seq > best_seq) {
        best_seq = out.last_assign_seq;
        best_tile = tile;
      }
    }
    if (best_seq > 0) {
      *ref = TileRef{number, best_tile};
      return true;
    }
  }
  (void)worker;
  return false;
}

std::vector<TileScheduler::Assignment> TileScheduler::Assign(WorkerNumber worker, absl::Time now) {
  std::vector<Assignment> out;
  auto wit = workers_.find(worker);
  if (wit == workers_.end() || wit->second.draining) return out;
  Worker& w = wit->second;
  int free = w.window - int(w.leases.size());
  int duplicate_budget = w.leases.empty() ? w.threads : 0;
  while (free > 0) {
    TileRef ref;
    bool duplicate = false;
    JobNumber number = 0;
    if (Job* job = PickJob(w, &number)) {
      const int32_t tile = job->pending.front();
      job->pending.pop_front();
      job->queued[tile] = 0;
      ref = TileRef{number, tile};
    } else if (duplicate_budget > 0 && PickDuplicate(worker, w, &ref)) {
      duplicate = true;
      --duplicate_budget;
      ++duplicates_dispatched_;
    } else {
      break;
    }
    Job& job = jobs_.at(ref.job);
    job.started = true;
    Outstanding& o = job.outstanding[ref.tile];
    o.last_assign_seq = next_assign_seq_++;
    o.holders.push_back(worker);
    const absl::Time deadline = now + options_.tile_lease;
    w.leases[ref] = Lease{now, deadline};
    out.push_back(Assignment{ref, job.tiles[ref.tile], deadline, duplicate});
    --free;
  }
  return out;
}

void TileScheduler::UpdateRate(Worker& w, absl::Time now) {
  ++w.rate_count;
  const absl::Duration elapsed = now - w.rate_start;
  if (elapsed < absl::Milliseconds(100)) return;
  const double inst = double(w.rate_count) / absl::ToDoubleSeconds(elapsed);
  w.rate = w.rate == 0.0 ? inst : 0.5 * w.rate + 0.5 * inst;
  w.rate_count = 0;
  w.rate_start = now;
  if (w.render_seconds > 0.0) return;  // UpdateWindow sizes it from render times.
  SetWindow(w, std::ceil(w.rate * absl::ToDoubleSeconds(options_.window_target)));
}

// threads + `ahead` tiles, at least one more than threads, at most what the worker and the
// coordinator allow.
void TileScheduler::SetWindow(Worker& w, double ahead) const {
  const int cap = std::min(w.max_in_flight, options_.max_window);
  w.window = std::clamp(w.threads + int(std::min(ahead, 1e6)), std::min(w.threads + 1, cap), cap);
}

// The completion rate alone under-sizes the window of a worker far away: a window too small for
// the round trip caps the rate at window / round trip, and that rate keeps the window small
// (bench/results/loadtest.md). With the worker's own times the window covers what the worker can
// render in one round trip plus window_target:
// threads + ceil(threads / render_seconds * (round_trip + window_target)). The round trip leaves
// out the time a tile waits in the worker, so a larger window's queueing does not feed back.
void TileScheduler::UpdateWindow(Worker& w, absl::Duration round_trip, absl::Duration render_time) {
  const double render = absl::ToDoubleSeconds(render_time);
  const double trip = absl::ToDoubleSeconds(round_trip);
  const bool first = w.render_seconds == 0.0;
  w.render_seconds = first ? render : 0.8 * w.render_seconds + 0.2 * render;
  w.round_trip = first ? trip : 0.8 * w.round_trip + 0.2 * trip;
  const double rate = double(w.threads) / std::max(w.render_seconds, 1e-6);
  SetWindow(w, std::ceil(rate * (w.round_trip + absl::ToDoubleSeconds(options_.window_target))));
}

TileScheduler::ResultCheck TileScheduler::CheckResult(WorkerNumber worker, TileRef ref,
                                                      const TileRect& rect) const {
  auto jit = jobs_.find(ref.job);
  if (jit == jobs_.end() || ref.tile < 0 || ref.tile >= int32_t(jit->second.tiles.size())) {
    return ResultCheck::kUnknownJob;
  }
  if (jit->second.done[ref.tile]) return ResultCheck::kDone;
  auto wit = workers_.find(worker);
  if (wit == workers_.end() || !wit->second.leases.contains(ref)) return ResultCheck::kNotHeld;
  if (rect != jit->second.tiles[ref.tile]) return ResultCheck::kWrongRect;
  return ResultCheck::kHeld;
}

TileScheduler::CompleteResult TileScheduler::Complete(WorkerNumber worker, TileRef ref,
                                                      absl::Time now, absl::Duration render_time,
                                                      absl::Duration held_time) {
  CompleteResult result;
  auto jit = jobs_.find(ref.job);
  if (jit == jobs_.end() || ref.tile < 0 || ref.tile >= int32_t(jit->second.tiles.size())) {
    return result;
  }
  Job& job = jit->second;
  auto wit = workers_.find(worker);
  bool held = false;
  absl::Time assigned = absl::InfinitePast();
  if (wit != workers_.end()) {
    if (auto lease = wit->second.leases.find(ref); lease != wit->second.leases.end()) {
      held = true;
      assigned = lease->second.assigned;
      wit->second.leases.erase(lease);
      wit->second.last_seen = std::max(wit->second.last_seen, now);
      UpdateRate(wit->second, now);
      if (render_time > absl::ZeroDuration() && held_time >= render_time) {
        UpdateWindow(wit->second, std::max(absl::ZeroDuration(), now - assigned - held_time),
                     render_time);
      }
    }
  }
  if (job.done[ref.tile]) {
    result.outcome = CompleteResult::kDuplicate;
    return result;
  }
  if (!held) {
    result.outcome = CompleteResult::kNotHeld;
    return result;
  }
  auto oit = job.outstanding.find(ref.tile);
  result.outcome = CompleteResult::kAccepted;
  result.assigned = assigned;
  job.done[ref.tile] = 1;
  ++job.done_count;
  if (oit != job.outstanding.end()) {
    for (WorkerNumber other : oit->second.holders) {
      if (other == worker) continue;
      auto owit = workers_.find(other);
      if (owit != workers_.end()) owit->second.leases.erase(ref);
      result.other_holders.push_back(other);
    }
    job.outstanding.erase(oit);
  }
  result.job_done = job.done_count == int64_t(job.tiles.size());
  return result;
}

bool TileScheduler::BadTile(WorkerNumber worker, TileRef ref) {
  auto wit = workers_.find(worker);
  if (wit == workers_.end() || !wit->second.leases.erase(ref)) return false;
  Requeue(ref, worker);
  if (++wit->second.bad_tiles[ref.job] < options_.bad_tile_limit) return false;
  Blocklist(worker, ref.job);
  return true;
}

void TileScheduler::Blocklist(WorkerNumber worker, JobNumber job) {
  auto wit = workers_.find(worker);
  if (wit == workers_.end()) return;
  Worker& w = wit->second;
  w.blocklist.insert(job);
  std::vector<TileRef> held;
  for (const auto& [ref, lease] : w.leases) {
    if (ref.job == job) held.push_back(ref);
  }
  std::sort(held.begin(), held.end(),
            [](const TileRef& a, const TileRef& b) { return a.tile > b.tile; });
  for (const TileRef& ref : held) {
    w.leases.erase(ref);
    Requeue(ref, worker);
  }
}

bool TileScheduler::Blocklisted(WorkerNumber worker, JobNumber job) const {
  auto wit = workers_.find(worker);
  return wit != workers_.end() && wit->second.blocklist.contains(job);
}

bool TileScheduler::HasEligibleWorker(JobNumber job) const {
  for (const auto& [number, w] : workers_) {
    if (!w.draining && !w.blocklist.contains(job)) return true;
  }
  return false;
}

bool TileScheduler::Return(WorkerNumber worker, TileRef ref) {
  auto wit = workers_.find(worker);
  if (wit == workers_.end() || !wit->second.leases.erase(ref)) return false;
  Requeue(ref, worker);
  return true;
}

void TileScheduler::Requeue(TileRef ref, WorkerNumber holder) {
  auto jit = jobs_.find(ref.job);
  if (jit == jobs_.end()) return;
  Job& job = jit->second;
  auto oit = job.outstanding.find(ref.tile);
  if (oit != job.outstanding.end()) {
    auto& holders = oit->second.holders;
    holders.erase(std::remove(holders.begin(), holders.end(), holder), holders.end());
    if (!holders.empty()) return;  // Another copy is still out.
    job.outstanding.erase(oit);
  }
  if (!job.done[ref.tile] && !job.queued[ref.tile]) {
    job.pending.push_front(ref.tile);
    job.queued[ref.tile] = 1;
  }
}

TileScheduler::ExpireResult TileScheduler::Expire(absl::Time now) {
  ExpireResult result;
  for (auto& [number, w] : workers_) {
    if (now - w.last_seen > options_.heartbeat_timeout) {
      result.lost_workers.push_back(number);
      continue;
    }
    std::vector<TileRef> expired;
    for (const auto& [ref, lease] : w.leases) {
      if (lease.deadline < now) expired.push_back(ref);
    }
    std::sort(expired.begin(), expired.end(), [](const TileRef& a, const TileRef& b) {
      return std::tie(a.job, a.tile) > std::tie(b.job, b.tile);
    });
    for (const TileRef& ref : expired) {
      w.leases.erase(ref);
      auto jit = jobs_.find(ref.job);
      const bool was_queued = jit != jobs_.end() && jit->second.queued[ref.tile];
      Requeue(ref, number);
      if (jit != jobs_.end() && !was_queued && jit->second.queued[ref.tile]) ++result.requeued;
      result.expired_leases.emplace_back(number, ref);
    }
  }
  for (WorkerNumber lost : result.lost_workers) result.requeued += RemoveWorker(lost);
  return result;
}

int TileScheduler::InFlight(WorkerNumber worker) const {
  auto it = workers_.find(worker);
  return it == workers_.end() ? 0 : int(it->second.leases.size());
}

int TileScheduler::Window(WorkerNumber worker) const {
  auto it = workers_.find(worker);
  return it == workers_.end() ? 0 : it->second.window;
}

int64_t TileScheduler::TilesDone(JobNumber job) const {
  auto it = jobs_.find(job);
  return it == jobs_.end() ? 0 : it->second.done_count;
}

int64_t TileScheduler::TilesInFlight(JobNumber job) const {
  auto it = jobs_.find(job);
  return it == jobs_.end() ? 0 : int64_t(it->second.outstanding.size());
}

bool TileScheduler::Started(JobNumber job) const {
  auto it = jobs_.find(job);
  return it != jobs_.end() && it->second.started;
}

std::vector<JobNumber> TileScheduler::QueuedJobs() const {
  std::vector<std::pair<std::pair<int, uint64_t>, JobNumber>> order;
  for (const auto& [number, job] : jobs_) {
    if (!job.started) order.push_back({{-job.priority, job.seq}, number});
  }
  std::sort(order.begin(), order.end());
  std::vector<JobNumber> out;
  for (const auto& entry : order) out.push_back(entry.second);
  return out;
}

std::map<int, int64_t> TileScheduler::QueuedTilesByPriority() const {
  std::map<int, int64_t> queued;
  for (const auto& [number, job] : jobs_) {
    // Every tile is done, out (outstanding) or waiting; `pending` may still list done tiles,
    // so the waiting ones are what the other two leave.
    queued[job.priority] +=
        int64_t(job.tiles.size()) - job.done_count - int64_t(job.outstanding.size());
  }
  return queued;
}

bool TileScheduler::AnyQueuedTiles() const {
  for (const auto& [number, job] : jobs_) {
    for (int32_t tile : job.pending) {
      if (!job.done[tile]) return true;
    }
  }
  return false;
}

}  // namespace tilecast::server
