#include "worker/session.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/wire/wire.h"

namespace tilecast::worker {
namespace {

v1::TileRef Ref(const std::string& job_id, int32_t tile) {
  v1::TileRef ref;
  ref.set_job_id(job_id);
  ref.set_tile_index(tile);
  return ref;
}

}  // namespace

WorkerSession::WorkerSession(Options options, absl::Time now)
    : options_(std::move(options)), last_connected_(now) {}

void WorkerSession::Start(absl::Time now) {
  if (state_ == State::kIdle) OpenStream(now);
}

void WorkerSession::OpenStream(absl::Time now) {
  ++stream_;
  state_ = State::kConnecting;
  reconnect_at_ = absl::InfiniteFuture();
  // The Attach stream has no deadline (it lives as long as the session), so the session cancels
  // it itself if the coordinator does not answer the registration in time.
  register_deadline_ = now + options_.register_timeout;
  actions_.open_stream = true;
  v1::AttachRequest reg;
  reg.mutable_register_()->set_name(options_.name);
  reg.mutable_register_()->set_threads(options_.threads);
  reg.mutable_register_()->set_max_in_flight(options_.max_in_flight);
  reg.mutable_register_()->set_protocol_version(1);
  actions_.messages.push_back(std::move(reg));
}

void WorkerSession::OnMessage(const v1::AttachResponse& message, absl::Time now) {
  if (state_ == State::kConnecting) {
    if (message.has_registered()) {
      HandleRegistered(message.registered(), now);
    } else {
      // Anything else first is not the protocol this worker speaks: treat it as a failed
      // connection attempt (the stream closes and the back-off applies).
      cancel_reason_ = absl::UnavailableError("the coordinator did not answer with `registered`");
      actions_.cancel_stream = true;
    }
    Flush(now);
    return;
  }
  if (state_ != State::kRegistered && state_ != State::kHalfClosed) return;
  if (message.has_assignments()) {
    HandleAssignments(message.assignments(), now);
  } else if (message.has_cancel()) {
    HandleCancel(message.cancel());
  }
  Dispatch();
  Flush(now);
}

void WorkerSession::HandleRegistered(const v1::WorkerRegistered& registered, absl::Time now) {
  state_ = State::kRegistered;
  register_deadline_ = absl::InfiniteFuture();
  reconnect_delay_ = kFirstReconnectDelay;
  heartbeat_interval_ =
      std::max(kMinHeartbeatInterval, wire::FromProto(registered.heartbeat_timeout()) / 4);
  next_heartbeat_ = now;  // The first heartbeat goes at once.
  spdlog::info("event=registered worker_id={} coordinator={} heartbeat={}", registered.worker_id(),
               options_.coordinator, absl::FormatDuration(heartbeat_interval_));
  if (draining_) {  // Drain() ran while connecting.
    v1::AttachRequest drain;
    drain.mutable_drain();
    control_out_.push_back(std::move(drain));
  }
}

void WorkerSession::HandleAssignments(const v1::TileAssignments& assignments, absl::Time now) {
  for (const v1::JobSpec& spec : assignments.jobs()) {
    if (jobs_.contains(spec.job_id())) continue;
    Job& job = jobs_[spec.job_id()];
    job.id = spec.job_id();
    job.digest = spec.bundle_digest();
    job.settings = wire::FromProto(spec.settings());
    // The coordinator validated the precision, so an unknown value means a newer coordinator;
    // guessing an encoding would give it tiles it decodes wrongly, so the job fails instead.
    absl::StatusOr<TilePrecision> precision =
        wire::FromProto(spec.tile_precision(), "JobSpec.tile_precision");
    if (!precision.ok()) {
      FailJob(job, precision.status());
      continue;
    }
    job.precision = *precision;
    if (draining_) continue;  // Its tiles all go back; no point fetching the scene.
    job.build = next_build_++;
    actions_.build.push_back(SceneRequest{job.build, job.id, job.digest, spec.bundle()});
  }
  std::vector<v1::TileRef> back;
  for (const v1::TileAssignment& t : assignments.tiles()) {
    auto it = jobs_.find(t.job_id());
    if (draining_ || it == jobs_.end() || it->second.failed) {
      back.push_back(Ref(t.job_id(), t.tile_index()));
      continue;
    }
    queue_.push_back(QueuedTile{t.job_id(), t.tile_index(), wire::FromProto(t.rect()), now});
  }
  ReturnTiles(std::move(back));
}

void WorkerSession::HandleCancel(const v1::CancelWork& cancel) {
  for (const std::string& id : cancel.job_ids()) {
    DropQueued([&](const QueuedTile& t) { return t.job_id == id; });
    CancelRunning([&](const RunningTile& r) { return r.job_id == id; });
    // Forgetting the job also discards its scene build if one is under way (its ticket no
    // longer matches) and lets go of the scene so the cache may evict it.
    jobs_.erase(id);
  }
  if (cancel.job_ids_size() > 0) actions_.trim_cache = true;
  for (const v1::TileRef& ref : cancel.tiles()) {
    const auto same = [&](const auto& t) {
      return t.tile == ref.tile_index() && t.job_id == ref.job_id();
    };
    DropQueued(same);
    CancelRunning(same);
  }
}

template <typename Match>
void WorkerSession::DropQueued(const Match& match) {
  const size_t before = queue_.size();
  std::erase_if(queue_, match);
  counters_.tiles_cancelled += int64_t(before - queue_.size());
}

template <typename Match>
void WorkerSession::CancelRunning(const Match& match) {
  for (auto& [ticket, running] : running_) {
    if (running.cancelled || running.stream != stream_ || !match(running)) continue;
    running.cancelled = true;
    actions_.cancel.push_back(ticket);
  }
}

void WorkerSession::ReturnTiles(std::vector<v1::TileRef> tiles) {
  if (tiles.empty()) return;
  v1::AttachRequest back;
  for (v1::TileRef& ref : tiles) *back.mutable_return_tiles()->add_tiles() = std::move(ref);
  control_out_.push_back(std::move(back));
}

void WorkerSession::FailJob(Job& job, const absl::Status& status) {
  if (job.failed) return;
  job.failed = true;
  job.scene.reset();
  DropQueued([&](const QueuedTile& t) { return t.job_id == job.id; });
  spdlog::error("event=job_failed job={} error=\"{}\"", job.id, std::string(status.message()));
  v1::AttachRequest m;
  m.mutable_job_failure()->set_job_id(job.id);
  m.mutable_job_failure()->set_code(int32_t(status.code()));
  m.mutable_job_failure()->set_message(wire::ProtoSafeText(status.message()));
  control_out_.push_back(std::move(m));
}

void WorkerSession::Dispatch() {
  // running_ also holds tiles of an earlier stream until the pool reports them: they still
  // occupy a render thread.
  for (auto it = queue_.begin(); it != queue_.end() && int(running_.size()) < options_.threads;) {
    auto job = jobs_.find(it->job_id);
    if (job == jobs_.end() || !job->second.scene_ready) {
      ++it;  // Its scene is not ready yet: later tiles of other jobs may go first.
      continue;
    }
    Job& j = job->second;
    const RenderTicket ticket = next_render_++;
    running_[ticket] = RunningTile{it->job_id, it->tile, it->rect, it->received, stream_};
    // A scene this job built counts once as a build; every other tile found it ready.
    if (j.scene_built_here && !j.first_tile_dispatched) {
      j.first_tile_dispatched = true;
    } else {
      ++counters_.scene_cache_hits;
    }
    actions_.render.push_back(
        RenderRequest{ticket, it->job_id, it->tile, j.scene, j.settings, it->rect, j.precision});
    it = queue_.erase(it);
  }
}

void WorkerSession::OnSceneReady(BuildTicket ticket, std::shared_ptr<const RenderScene> scene,
                                 bool built, absl::Time now) {
  if (built) ++counters_.scene_builds;
  bool wanted = false;
  for (auto& [id, job] : jobs_) {
    if (job.build != ticket || job.failed) continue;
    job.scene_ready = true;
    job.scene_built_here = built;
    job.scene = std::move(scene);
    wanted = true;
    break;
  }
  // Not wanted: the job was cancelled or the stream closed while the scene was built. The scene
  // is let go, none of the job's tiles is rendered, and the cache may evict it again (it was
  // in use, hence kept, when it was inserted).
  if (!wanted) actions_.trim_cache = true;
  Dispatch();
  Flush(now);
}

void WorkerSession::OnSceneFailed(BuildTicket ticket, const absl::Status& status, absl::Time now) {
  for (auto& [id, job] : jobs_) {
    if (job.build == ticket) {
      FailJob(job, status);
      break;
    }
  }
  Flush(now);
}

void WorkerSession::OnRenderDone(RenderOutcome outcome, absl::Time now) {
  auto it = running_.find(outcome.ticket);
  if (it == running_.end()) return;
  RunningTile running = std::move(it->second);
  running_.erase(it);
  const bool current = running.stream == stream_;
  if (running.cancelled || outcome.status.code() == absl::StatusCode::kCancelled) {
    // Includes a tile that finished just as its cancel arrived: the coordinator no longer
    // wants it (another worker's copy won, or the job is gone), so it is not sent.
    ++counters_.tiles_cancelled;
  } else if (!outcome.status.ok()) {
    auto job = jobs_.find(running.job_id);
    if (current && job != jobs_.end()) FailJob(job->second, outcome.status);
  } else {
    ++counters_.tiles_rendered;
    counters_.rays += outcome.stats.total_rays();
    if (current && (state_ == State::kRegistered || state_ == State::kHalfClosed)) {
      v1::TileResult result;
      result.set_job_id(running.job_id);
      result.set_tile_index(running.tile);
      *result.mutable_rect() = wire::ToProto(running.rect);
      result.set_rgba(std::move(outcome.rgba));
      *result.mutable_rays() = wire::ToProto(outcome.stats);
      result.set_render_micros(outcome.render_micros);
      result.set_held_micros(absl::ToInt64Microseconds(now - running.received));
      if (results_out_.empty()) first_result_time_ = now;
      results_bytes_ += result.rgba().size();
      results_out_.push_back(std::move(result));
    }
  }
  Dispatch();
  Flush(now);
}

void WorkerSession::Drain(absl::Time now) {
  if (draining_ || state_ == State::kFinished) return;
  draining_ = true;
  spdlog::info("event=worker_draining queued={} rendering={}", queue_.size(), running_.size());
  if (state_ == State::kBackoff || state_ == State::kIdle) {
    state_ = State::kFinished;  // Not connected: nothing to hand back.
    reconnect_at_ = absl::InfiniteFuture();
    return;
  }
  if (state_ == State::kRegistered) {
    v1::AttachRequest drain;
    drain.mutable_drain();
    control_out_.push_back(std::move(drain));
    std::vector<v1::TileRef> back;
    for (const QueuedTile& t : queue_) back.push_back(Ref(t.job_id, t.tile));
    ReturnTiles(std::move(back));
  }
  queue_.clear();
  Flush(now);
}

void WorkerSession::OnStreamClosed(const absl::Status& status, absl::Time now) {
  if (state_ == State::kIdle || state_ == State::kBackoff || state_ == State::kFinished) return;
  const bool was_registered = state_ == State::kRegistered || state_ == State::kHalfClosed;
  if (was_registered) {
    spdlog::log(status.ok() ? spdlog::level::info : spdlog::level::warn,
                "event=session_ended code={} error=\"{}\"", int(status.code()),
                std::string(status.message()));
    last_connected_ = now;
  } else {
    spdlog::debug("event=connect_failed code={} error=\"{}\"", int(status.code()),
                  std::string(status.message()));
  }
  // A stream the session cancelled itself ends CANCELLED; the reason it was cancelled says more.
  last_error_ = cancel_reason_.ok() ? status : std::exchange(cancel_reason_, absl::OkStatus());
  // The coordinator requeued everything this session held, so nothing of it is kept: results
  // of tiles still rendering are not sent, and their renders are stopped.
  ++stream_;
  for (auto& [ticket, running] : running_) {
    if (running.cancelled) continue;
    running.cancelled = true;
    actions_.cancel.push_back(ticket);
  }
  queue_.clear();
  if (!jobs_.empty()) actions_.trim_cache = true;
  jobs_.clear();
  results_out_.clear();
  results_bytes_ = 0;
  control_out_.clear();
  actions_.messages.clear();  // Unwritten messages were for the closed stream.
  actions_.half_close = false;
  register_deadline_ = absl::InfiniteFuture();
  next_heartbeat_ = absl::InfiniteFuture();
  if (draining_) {
    state_ = State::kFinished;
    return;
  }
  if (now - last_connected_ > options_.reconnect_timeout) {
    final_status_ = absl::UnavailableError(absl::StrCat(
        "coordinator ", options_.coordinator, " unreachable for ",
        absl::FormatDuration(options_.reconnect_timeout), ": ", last_error_.message()));
    spdlog::error("event=giving_up error=\"{}\"", std::string(final_status_.message()));
    state_ = State::kFinished;
    return;
  }
  state_ = State::kBackoff;
  reconnect_at_ = now + reconnect_delay_;
  reconnect_delay_ = std::min(reconnect_delay_ * 2, kMaxReconnectDelay);
}

void WorkerSession::Tick(absl::Time now) {
  if (state_ == State::kBackoff && now >= reconnect_at_) {
    OpenStream(now);
    return;
  }
  if (state_ == State::kConnecting && now >= register_deadline_) {
    cancel_reason_ = absl::DeadlineExceededError(
        absl::StrCat("no `registered` within ", absl::FormatDuration(options_.register_timeout)));
    register_deadline_ = absl::InfiniteFuture();
    actions_.cancel_stream = true;
    return;
  }
  Flush(now);
}

bool WorkerSession::ResultsDue(absl::Time now) const {
  if (results_out_.empty()) return false;
  return !control_out_.empty() || results_out_.size() >= kResultBatchTiles ||
         results_bytes_ >= kMaxResultBatchBytes || Idle() ||
         now >= first_result_time_ + kResultLinger;
}

void WorkerSession::Flush(absl::Time now) {
  if (state_ != State::kRegistered) {
    if (state_ != State::kConnecting) control_out_.clear();
    return;
  }
  const bool results_due = ResultsDue(now);
  for (v1::AttachRequest& m : control_out_) actions_.messages.push_back(std::move(m));
  control_out_.clear();
  if (results_due) {
    // One message carries up to kMaxResultBatchBytes of pixels; the rest follows at once.
    while (!results_out_.empty()) {
      v1::AttachRequest batch;
      size_t bytes = 0, taken = 0;
      for (; taken < results_out_.size() && bytes < kMaxResultBatchBytes; ++taken) {
        bytes += results_out_[taken].rgba().size();
        *batch.mutable_results()->add_results() = std::move(results_out_[taken]);
      }
      results_out_.erase(results_out_.begin(), results_out_.begin() + long(taken));
      results_bytes_ -= bytes;
      actions_.messages.push_back(std::move(batch));
      if (results_out_.size() < kResultBatchTiles && results_bytes_ < kMaxResultBatchBytes &&
          !Idle()) {
        break;  // What is left lingers again.
      }
    }
    first_result_time_ = now;
  }
  if (now >= next_heartbeat_) {
    actions_.messages.push_back(Heartbeat(/*with_tiles_held=*/true));
    next_heartbeat_ = now + heartbeat_interval_;
  }
  if (draining_ && Idle() && results_out_.empty()) {
    // Everything is delivered: say goodbye with the final counters; the coordinator closes
    // the stream.
    actions_.messages.push_back(Heartbeat(/*with_tiles_held=*/false));
    actions_.half_close = true;
    state_ = State::kHalfClosed;
    next_heartbeat_ = absl::InfiniteFuture();
    spdlog::info("event=drained");
  }
}

v1::AttachRequest WorkerSession::Heartbeat(bool with_tiles_held) const {
  v1::AttachRequest hb;
  v1::WorkerCounters* c = hb.mutable_heartbeat()->mutable_counters();
  c->set_tiles_rendered(counters_.tiles_rendered);
  c->set_tiles_cancelled(counters_.tiles_cancelled);
  c->set_scene_builds(counters_.scene_builds);
  c->set_scene_cache_hits(counters_.scene_cache_hits);
  c->set_rays(counters_.rays);
  if (with_tiles_held) {
    hb.mutable_heartbeat()->set_tiles_held(int32_t(queue_.size() + running_.size()));
  }
  return hb;
}

SessionActions WorkerSession::TakeActions() { return std::exchange(actions_, SessionActions{}); }

absl::Time WorkerSession::NextWakeup() const {
  switch (state_) {
    case State::kBackoff:
      return reconnect_at_;
    case State::kConnecting:
      return register_deadline_;
    case State::kRegistered: {
      absl::Time wake = next_heartbeat_;
      if (!results_out_.empty()) wake = std::min(wake, first_result_time_ + kResultLinger);
      return wake;
    }
    default:
      return absl::InfiniteFuture();
  }
}

}  // namespace tilecast::worker
