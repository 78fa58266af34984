// One job's live picture for every browser watching it: a single WatchJob stream (tiles
// included, stored ones replayed first), the display image built from its tiles
// (display_image.h), and a bounded queue of server-sent events per browser.
//
// The stream's thread never waits for a browser. A browser whose queue grows past its bound
// (it reads slower than tiles land) loses the queue and gets a fresh snapshot instead, so a slow
// page costs the coordinator at most that bound and never holds up the others.
#pragma once

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/time/time.h"
#include "common/sync/sync.h"
#include "server/web/display_image.h"
#include "tilecast/v1/render_service.grpc.pb.h"

namespace tilecast::server::web {

// JobStatus as the dashboard's JSON has it (protobuf JSON, snake_case names) plus "can_act":
// whether the viewing user may cancel it or change its priority.
std::string JobJson(const v1::JobStatus& status, bool can_act);

class JobHub {
 public:
  struct Options {
    std::shared_ptr<grpc::Channel> channel;
    std::string job_id;
    std::string token;  // The stream's credential: the first watcher's.
    int max_display_side = 1024;
    size_t max_queued_bytes = 8 << 20;  // Per browser.
    std::filesystem::path scratch_dir;  // For decoding a finished job's image.
  };
  class Subscriber;

  explicit JobHub(Options options);
  ~JobHub();  // Stops the stream and waits for its thread.
  JobHub(const JobHub&) = delete;
  JobHub& operator=(const JobHub&) = delete;

  std::shared_ptr<Subscriber> Subscribe(bool can_act) ABSL_LOCKS_EXCLUDED(mu_);
  void Unsubscribe(const std::shared_ptr<Subscriber>& subscriber) ABSL_LOCKS_EXCLUDED(mu_);
  int subscribers() const ABSL_LOCKS_EXCLUDED(mu_);
  // The next text to send to `subscriber`, waiting at most `wait`: its snapshot first, then
  // the events queued since. Empty when there was nothing (the caller sends a keep-alive).
  // `*end`: the stream to the browser ends after this text (the job ended, or the hub stopped).
  std::string Next(Subscriber& subscriber, absl::Duration wait, bool* end) ABSL_LOCKS_EXCLUDED(mu_);
  void Stop() ABSL_LOCKS_EXCLUDED(mu_);

 private:
  struct Event {
    std::shared_ptr<const std::string> text;        // With can_act false, or the only text.
    std::shared_ptr<const std::string> actor_text;  // With can_act true; null if the same.
    bool end = false;
  };
  void Run();
  bool Watch(v1::RenderService::Stub& stub, grpc::Status* status) ABSL_LOCKS_EXCLUDED(mu_);
  void Apply(const v1::WatchJobResponse& response) ABSL_LOCKS_EXCLUDED(mu_);
  void FinishCompleted(v1::RenderService::Stub& stub) ABSL_LOCKS_EXCLUDED(mu_);
  void PublishEnd(const std::string& name, const std::string& data, const std::string& actor_data)
      ABSL_LOCKS_EXCLUDED(mu_);
  void PushLocked(Event event) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StatusEventsLocked(Event* event, const char* name) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  std::string SnapshotLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void PaintLocked(const TileRect& display_rect, const std::vector<uint16_t>& halves)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const Options options_;
  mutable Mutex mu_;
  CondVar cv_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  grpc::ClientContext* context_ ABSL_GUARDED_BY(mu_) = nullptr;
  std::vector<std::shared_ptr<Subscriber>> subscribers_ ABSL_GUARDED_BY(mu_);
  // The picture: set once the first status gives the image size.
  bool have_frame_ ABSL_GUARDED_BY(mu_) = false;
  int width_ ABSL_GUARDED_BY(mu_) = 0;
  int height_ ABSL_GUARDED_BY(mu_) = 0;
  DisplaySize display_ ABSL_GUARDED_BY(mu_);
  std::vector<uint16_t> pixels_ ABSL_GUARDED_BY(mu_);  // Display RGBA, binary16.
  std::vector<uint8_t> covered_ ABSL_GUARDED_BY(mu_);  // Per display pixel.
  int64_t covered_count_ ABSL_GUARDED_BY(mu_) = 0;
  std::string tile_meta_json_ ABSL_GUARDED_BY(mu_);  // Every tile so far, comma-separated.
  v1::JobStatus status_ ABSL_GUARDED_BY(mu_);
  bool ended_ ABSL_GUARDED_BY(mu_) = false;
  Event end_event_ ABSL_GUARDED_BY(mu_);
  std::thread thread_;
};

}  // namespace tilecast::server::web
