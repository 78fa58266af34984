#include "worker/render_pool.h"

#include <utility>

#include "worker/core/render.h"

namespace tilecast::worker {

RenderPool::RenderPool(int threads, DoneCallback on_done, RenderFunction render)
    : on_done_(std::move(on_done)),
      render_(render ? std::move(render)
                     : RenderFunction([](const RenderRequest& request, const CancelToken& token,
                                         std::span<float> rgba, RenderStats* stats) {
                         return RenderTile(*request.scene, request.settings, request.rect, &token,
                                           rgba, stats);
                       })) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { RenderLoop(); });
}

RenderPool::~RenderPool() { Stop(); }

void RenderPool::Submit(RenderRequest request) {
  auto token = std::make_shared<CancelToken>();
  MutexLock lock(&mu_);
  tokens_[request.ticket] = token;
  queue_.push_back(Pending{std::move(request), std::move(token)});
}

void RenderPool::Cancel(RenderTicket ticket) {
  MutexLock lock(&mu_);
  auto it = tokens_.find(ticket);
  if (it != tokens_.end()) it->second->Cancel();
}

void RenderPool::Stop() {
  std::deque<Pending> abandoned;
  {
    MutexLock lock(&mu_);
    stopping_ = true;
    for (auto& [ticket, token] : tokens_) token->Cancel();
    abandoned.swap(queue_);
  }
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
  for (Pending& p : abandoned) {
    {
      MutexLock lock(&mu_);
      tokens_.erase(p.request.ticket);
    }
    RenderOutcome outcome;
    outcome.ticket = p.request.ticket;
    outcome.status = absl::CancelledError("the worker is stopping");
    on_done_(std::move(outcome));
  }
}

void RenderPool::RenderLoop() {
  while (true) {
    Pending pending;
    {
      MutexLock lock(&mu_);
      mu_.Await(absl::Condition(this, &RenderPool::HasWorkOrStopping));
      if (stopping_) return;
      pending = std::move(queue_.front());
      queue_.pop_front();
    }
    RenderOutcome outcome = Render(pending);
    {
      MutexLock lock(&mu_);
      tokens_.erase(pending.request.ticket);
    }
    on_done_(std::move(outcome));
  }
}

RenderOutcome RenderPool::Render(const Pending& pending) {
  RenderOutcome outcome;
  outcome.ticket = pending.request.ticket;
  if (pending.token->cancelled()) {
    outcome.status = absl::CancelledError("cancelled before it started");
    return outcome;
  }
  std::vector<float> pixels(size_t(pending.request.rect.pixel_count()) * 4);
  const absl::Time start = absl::Now();
  outcome.status = render_(pending.request, *pending.token, pixels, &outcome.stats);
  outcome.render_micros = absl::ToInt64Microseconds(absl::Now() - start);
  // A token fired after the last row still means nobody wants the tile.
  if (outcome.status.ok() && pending.token->cancelled()) {
    outcome.status = absl::CancelledError("cancelled while rendering");
  }
  // The one place tile pixels are encoded for the wire.
  if (outcome.status.ok()) outcome.rgba = EncodeTilePixels(pixels, pending.request.precision);
  return outcome;
}

}  // namespace tilecast::worker
