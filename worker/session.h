// The worker's side of the Attach protocol as a state machine: no threads, no I/O, no clock of
// its own (every input takes `now`), so reconnects, heartbeats, batching, drain and cancellation
// are unit tested without sleeping (tests/service/worker_session_test.cpp).
//
// Inputs: messages from the coordinator, local events (a tile finished, a scene is ready, drain
// was asked for, the stream closed) and Tick(now). Each input leaves its consequences in an
// outbox that TakeActions() empties: messages to write on the stream, tiles to render or cancel,
// scenes to build, and stream operations (open, cancel, half-close). The caller (the pump in
// worker.cpp) executes them and calls Tick() again at NextWakeup().
//
// Tiles are held in one queue in the coordinator's dispatch order and handed to the render pool
// only when their job's scene is ready and a render thread is free, so a job whose scene is
// still being fetched or built never occupies a render thread, and cancels and drains of queued
// tiles are decided here without racing the pool.
//
// Not thread-safe; the pump calls it under its lock.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/types/image.h"
#include "common/types/render_settings.h"
#include "common/types/tile_codec.h"
#include "tilecast/v1/worker_service.pb.h"

namespace tilecast {
class RenderScene;
}  // namespace tilecast

namespace tilecast::worker {

// Result batching: results linger up to kResultLinger so that several travel in one message
// (fewer writes and wake-ups on both sides); a batch goes at once when it holds kResultBatchTiles
// tiles or kMaxResultBatchBytes of pixels, when the worker has nothing left to render (end of a
// job), and together with control messages.
inline constexpr size_t kMaxResultBatchBytes = 1 << 20;
inline constexpr size_t kResultBatchTiles = 32;
inline constexpr absl::Duration kResultLinger = absl::Milliseconds(10);
// Reconnect back-off: starts here, doubles per failed attempt up to the cap, and starts over
// after a session that registered.
inline constexpr absl::Duration kFirstReconnectDelay = absl::Milliseconds(100);
inline constexpr absl::Duration kMaxReconnectDelay = absl::Seconds(2);
// Heartbeats go every quarter of the coordinator's heartbeat timeout, but never more often.
inline constexpr absl::Duration kMinHeartbeatInterval = absl::Milliseconds(50);

using RenderTicket = uint64_t;  // Names one render request for its whole life.
using BuildTicket = uint64_t;   // Names one scene request.

struct RenderRequest {
  RenderTicket ticket = 0;
  std::string job_id;  // For logs and tests; the pool needs only the rest.
  int32_t tile = 0;
  std::shared_ptr<const RenderScene> scene;
  RenderSettings settings;
  TileRect rect;
  TilePrecision precision = TilePrecision::kFloat32;
};

struct SceneRequest {
  BuildTicket ticket = 0;
  std::string job_id;
  std::string digest;  // Scene cache key.
  v1::SceneBundle bundle;
};

// What the render pool reports for a request.
struct RenderOutcome {
  RenderTicket ticket = 0;
  absl::Status status;  // kCancelled when its cancellation stopped it.
  std::string rgba;     // Encoded pixels (status OK only).
  RenderStats stats;
  int64_t render_micros = 0;
};

struct SessionActions {
  std::vector<v1::AttachRequest> messages;  // To write on the stream, in this order.
  std::vector<RenderRequest> render;
  std::vector<RenderTicket> cancel;  // Stop these renders (their outcome is still reported).
  std::vector<SceneRequest> build;
  bool open_stream = false;    // Open a new Attach stream (then write `messages` on it).
  bool cancel_stream = false;  // Abort the current stream (registration timed out).
  bool half_close = false;     // WritesDone after `messages`: the drain is complete.
  bool trim_cache = false;     // A job's scene was let go: the cache may evict it.
  bool empty() const {
    return messages.empty() && render.empty() && cancel.empty() && build.empty() && !open_stream &&
           !cancel_stream && !half_close && !trim_cache;
  }
};

class WorkerSession {
 public:
  struct Options {
    std::string coordinator;  // For messages only.
    std::string name;
    int threads = 1;
    int max_in_flight = 1;
    absl::Duration reconnect_timeout = absl::Seconds(60);
    absl::Duration register_timeout = absl::Seconds(60);  // Stream open -> `registered`.
  };
  // The tile counters the session owns (the scene storage counters are the provider's).
  struct Counters {
    int64_t tiles_rendered = 0;
    int64_t tiles_cancelled = 0;
    int64_t scene_builds = 0;
    int64_t scene_cache_hits = 0;  // Tiles rendered with a scene this job did not build.
    uint64_t rays = 0;
  };

  WorkerSession(Options options, absl::Time now);

  // Opens the first stream.
  void Start(absl::Time now);

  // Coordinator -> worker.
  void OnMessage(const v1::AttachResponse& message, absl::Time now);
  // The stream ended (its Read returned false and Finish gave `status`).
  void OnStreamClosed(const absl::Status& status, absl::Time now);
  void OnRenderDone(RenderOutcome outcome, absl::Time now);
  // `built` false: the cache already held the scene.
  void OnSceneReady(BuildTicket ticket, std::shared_ptr<const RenderScene> scene, bool built,
                    absl::Time now);
  void OnSceneFailed(BuildTicket ticket, const absl::Status& status, absl::Time now);
  // Stop taking tiles, hand queued ones back, finish those rendering, then close.
  void Drain(absl::Time now);
  // Timers: registration deadline, reconnect, result linger, heartbeat.
  void Tick(absl::Time now);

  SessionActions TakeActions();
  bool HasActions() const { return !actions_.empty(); }
  // When Tick must next run (InfiniteFuture: nothing is timed).
  absl::Time NextWakeup() const;

  // The worker is done: drained, or gave up reconnecting (final_status says which).
  bool finished() const { return state_ == State::kFinished; }
  const absl::Status& final_status() const { return final_status_; }
  bool registered() const { return state_ == State::kRegistered; }
  bool draining() const { return draining_; }
  int queued_tiles() const { return int(queue_.size()); }
  int running_tiles() const { return int(running_.size()); }
  const Counters& counters() const { return counters_; }
  absl::Duration heartbeat_interval() const { return heartbeat_interval_; }

 private:
  enum class State { kIdle, kConnecting, kRegistered, kHalfClosed, kBackoff, kFinished };
  struct Job {
    std::string id;
    std::string digest;
    RenderSettings settings;
    TilePrecision precision = TilePrecision::kFloat32;
    bool failed = false;
    BuildTicket build = 0;
    bool scene_ready = false;
    bool scene_built_here = false;  // This job's request built the BVH (not a cache hit).
    bool first_tile_dispatched = false;
    std::shared_ptr<const RenderScene> scene;  // Held while the job lives: keeps it cached.
  };
  struct QueuedTile {
    std::string job_id;
    int32_t tile = 0;
    TileRect rect;
    absl::Time received;
  };
  struct RunningTile {
    std::string job_id;
    int32_t tile = 0;
    TileRect rect;
    absl::Time received;
    uint64_t stream = 0;     // Results of an earlier stream are not sent.
    bool cancelled = false;  // Asked to stop: its result, if it still comes, is not sent.
  };

  void OpenStream(absl::Time now);
  void HandleRegistered(const v1::WorkerRegistered& registered, absl::Time now);
  void HandleAssignments(const v1::TileAssignments& assignments, absl::Time now);
  void HandleCancel(const v1::CancelWork& cancel);
  void FailJob(Job& job, const absl::Status& status);
  // Drops queued tiles matching `match`, counting them cancelled.
  template <typename Match>
  void DropQueued(const Match& match);
  template <typename Match>
  void CancelRunning(const Match& match);
  void ReturnTiles(std::vector<v1::TileRef> tiles);
  void Dispatch();  // Hands ready tiles to free render threads.
  // Sends what the batching policy, the heartbeat cadence and the drain say is due.
  void Flush(absl::Time now);
  bool ResultsDue(absl::Time now) const;
  bool Idle() const { return queue_.empty() && running_.empty(); }
  v1::AttachRequest Heartbeat(bool with_tiles_held) const;

  const Options options_;
  State state_ = State::kIdle;
  SessionActions actions_;
  absl::Status final_status_;
  absl::Status last_error_;     // How the last stream ended (for the giving-up message).
  absl::Status cancel_reason_;  // Why the session cancelled the current stream, if it did.
  absl::Time last_connected_;   // Start, or the end of the last session that registered.
  absl::Duration reconnect_delay_ = kFirstReconnectDelay;
  absl::Time reconnect_at_ = absl::InfiniteFuture();
  absl::Time register_deadline_ = absl::InfiniteFuture();
  absl::Duration heartbeat_interval_ = absl::ZeroDuration();
  absl::Time next_heartbeat_ = absl::InfiniteFuture();
  bool draining_ = false;
  uint64_t stream_ = 0;  // Incremented per stream opened and per stream closed.

  std::map<std::string, Job> jobs_;
  std::deque<QueuedTile> queue_;
  std::map<RenderTicket, RunningTile> running_;
  std::vector<v1::AttachRequest> control_out_;  // Sent before the next results batch.
  std::vector<v1::TileResult> results_out_;
  size_t results_bytes_ = 0;
  absl::Time first_result_time_;
  RenderTicket next_render_ = 1;
  BuildTicket next_build_ = 1;
  Counters counters_;
};

}  // namespace tilecast::worker
