// The worker's render threads. Each request gets its own CancelToken, owned by the pool through
// a shared_ptr, so Cancel() can reach a tile that is queued or rendering without pointers into
// another thread's stack. Every submitted request is reported exactly once through `on_done`
// (from a render thread, with no pool lock held): rendered, failed, or kCancelled.
//
//   RenderPool pool(4, [&](RenderOutcome outcome) { ... });
//   pool.Submit(request);   pool.Cancel(request.ticket);
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "common/sync/sync.h"
#include "worker/session.h"

namespace tilecast::worker {

class RenderPool {
 public:
  using DoneCallback = std::function<void(RenderOutcome)>;
  // Renders one tile into `rgba` (width * height * 4 floats); the default is RenderTile.
  using RenderFunction = std::function<absl::Status(const RenderRequest&, const CancelToken&,
                                                    std::span<float> rgba, RenderStats*)>;

  RenderPool(int threads, DoneCallback on_done, RenderFunction render = {});
  ~RenderPool();  // Stop().
  RenderPool(const RenderPool&) = delete;
  RenderPool& operator=(const RenderPool&) = delete;

  void Submit(RenderRequest request);
  // Stops the request between rows if it is rendering, before it starts if it is queued; its
  // outcome is then kCancelled. Unknown tickets (already reported) are ignored.
  void Cancel(RenderTicket ticket);
  // Cancels everything and joins the threads; queued requests are reported cancelled.
  void Stop();

  int threads() const { return int(threads_.size()); }

 private:
  struct Pending {
    RenderRequest request;
    std::shared_ptr<CancelToken> token;
  };
  void RenderLoop();
  bool HasWorkOrStopping() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return stopping_ || !queue_.empty();
  }
  RenderOutcome Render(const Pending& pending);

  const DoneCallback on_done_;
  const RenderFunction render_;
  Mutex mu_;
  std::deque<Pending> queue_ ABSL_GUARDED_BY(mu_);
  // Tokens of every request not yet reported, queued or rendering.
  std::map<RenderTicket, std::shared_ptr<CancelToken>> tokens_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;  // Written only by the constructor and Stop().
};

}  // namespace tilecast::worker
