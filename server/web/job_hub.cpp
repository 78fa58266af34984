#include "server/web/job_hub.h"

#include <google/protobuf/util/json_util.h>

#include <algorithm>
#include <fstream>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/types/image_format.h"
#include "common/types/job_state.h"
#include "common/wire/wire.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"
#include "worker/image/image_io.h"

namespace tilecast::server::web {

class JobHub::Subscriber {
 public:
  explicit Subscriber(bool can_act) : can_act(can_act) {}
  const bool can_act;
  std::deque<std::shared_ptr<const std::string>> queue;
  size_t queued_bytes = 0;
  bool needs_snapshot = true;  // Also what a new browser starts with.
  bool end_queued = false;     // The last queued text ends the stream.
};

std::string JobJson(const v1::JobStatus& status, bool can_act) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(status, &json, options);
  nlohmann::json doc = nlohmann::json::parse(json, nullptr, /*allow_exceptions=*/false);
  if (!doc.is_object()) doc = nlohmann::json::object();
  doc["can_act"] = can_act;
  return doc.dump();
}

namespace {

bool IsTerminal(v1::JobState state) {
  const absl::StatusOr<JobState> parsed = wire::FromProto(state);
  return parsed.ok() && tilecast::IsTerminal(*parsed);
}

std::string Base64Halves(const std::vector<uint16_t>& halves) {
  // Binary16 little-endian, as the wire's tile pixels (this is a little-endian machine's memory).
  return absl::Base64Escape(
      absl::string_view(reinterpret_cast<const char*>(halves.data()), halves.size() * 2));
}

std::string SseEvent(const char* name, const std::string& data) {
  return absl::StrCat("event: ", name, "\ndata: ", data, "\n\n");
}

nlohmann::json TileMeta(const TileRect& rect, const TileRect& display, const std::string& worker,
                        int64_t render_micros) {
  return {{"rect", {rect.x0, rect.y0, rect.x1, rect.y1}},
          {"display", {display.x0, display.y0, display.x1, display.y1}},
          {"worker_id", worker},
          {"render_micros", render_micros}};
}

}  // namespace

JobHub::JobHub(Options options) : options_(std::move(options)) {
  thread_ = std::thread([this] { Run(); });
}

JobHub::~JobHub() {
  Stop();
  if (thread_.joinable()) thread_.join();
}

void JobHub::Stop() {
  MutexLock lock(&mu_);
  stopping_ = true;
  if (context_ != nullptr) context_->TryCancel();
  cv_.SignalAll();
}

std::shared_ptr<JobHub::Subscriber> JobHub::Subscribe(bool can_act) {
  auto subscriber = std::make_shared<Subscriber>(can_act);
  MutexLock lock(&mu_);
  subscribers_.push_back(subscriber);
  return subscriber;
}

void JobHub::Unsubscribe(const std::shared_ptr<Subscriber>& subscriber) {
  MutexLock lock(&mu_);
  subscribers_.erase(std::remove(subscribers_.begin(), subscribers_.end(), subscriber),
                     subscribers_.end());
}

int JobHub::subscribers() const {
  MutexLock lock(&mu_);
  return int(subscribers_.size());
}

std::string JobHub::Next(Subscriber& s, absl::Duration wait, bool* end) {
  *end = false;
  MutexLock lock(&mu_);
  const absl::Time deadline = absl::Now() + wait;
  while (!stopping_ && !(s.needs_snapshot && (have_frame_ || ended_)) && s.queue.empty()) {
    if (cv_.WaitWithTimeout(&mu_, deadline - absl::Now())) break;
  }
  if (s.needs_snapshot && ended_ && !have_frame_) {  // The watch failed before any status.
    *end = true;
    return *end_event_.text;
  }
  if (s.needs_snapshot && have_frame_) {
    s.needs_snapshot = false;
    s.queue.clear();
    s.queued_bytes = 0;
    std::string text = SnapshotLocked();
    Event status;
    StatusEventsLocked(&status, "status");
    absl::StrAppend(&text, s.can_act && status.actor_text ? *status.actor_text : *status.text);
    if (ended_) {
      const Event& e = end_event_;
      absl::StrAppend(&text, s.can_act && e.actor_text ? *e.actor_text : *e.text);
      *end = true;
    }
    return text;
  }
  if (!s.queue.empty()) {
    std::shared_ptr<const std::string> text = std::move(s.queue.front());
    s.queue.pop_front();
    s.queued_bytes -= text->size();
    *end = s.queue.empty() && s.end_queued;
    return *text;
  }
  *end = stopping_;
  return "";
}

void JobHub::PushLocked(Event event) {
  for (const auto& s : subscribers_) {
    if (s->needs_snapshot) continue;  // Its snapshot will hold this.
    const std::shared_ptr<const std::string>& text =
        s->can_act && event.actor_text ? event.actor_text : event.text;
    if (s->queued_bytes + text->size() > options_.max_queued_bytes) {
      s->queue.clear();
      s->queued_bytes = 0;
      s->needs_snapshot = true;
      continue;
    }
    s->queue.push_back(text);
    s->queued_bytes += text->size();
    s->end_queued = event.end;
  }
  cv_.SignalAll();
}

void JobHub::StatusEventsLocked(Event* event, const char* name) const {
  event->text = std::make_shared<const std::string>(SseEvent(name, JobJson(status_, false)));
  event->actor_text = std::make_shared<const std::string>(SseEvent(name, JobJson(status_, true)));
}

std::string JobHub::SnapshotLocked() const {
  std::string text = absl::StrCat(
      "event: snapshot\ndata: {\"width\":", width_, ",\"height\":", height_,
      ",\"display_width\":", display_.width, ",\"display_height\":", display_.height,
      ",\"rgba\":\"", Base64Halves(pixels_), "\",\"tiles\":[", tile_meta_json_, "]}\n\n");
  return text;
}

void JobHub::PaintLocked(const TileRect& d, const std::vector<uint16_t>& halves) {
  size_t at = 0;
  for (int v = d.y0; v < d.y1; ++v) {
    const size_t row = size_t(v) * size_t(display_.width);
    std::copy_n(halves.begin() + ptrdiff_t(at), size_t(d.width()) * 4,
                pixels_.begin() + ptrdiff_t((row + size_t(d.x0)) * 4));
    at += size_t(d.width()) * 4;
    for (int u = d.x0; u < d.x1; ++u) {
      uint8_t& c = covered_[row + size_t(u)];
      covered_count_ += c == 0;
      c = 1;
    }
  }
}

void JobHub::Apply(const v1::WatchJobResponse& response) {
  const v1::JobStatus& status = response.status();
  int width, height;
  DisplaySize display;
  {
    MutexLock lock(&mu_);
    if (!have_frame_) {
      width_ = status.settings().width();
      height_ = status.settings().height();
      display_ = DisplaySizeFor(width_, height_, options_.max_display_side);
      pixels_.assign(size_t(display_.pixel_count()) * 4, 0);
      covered_.assign(size_t(display_.pixel_count()), 0);
      have_frame_ = true;
    }
    width = width_;
    height = height_;
    display = display_;
  }
  // Decimate and encode without the lock; only this thread writes the picture.
  const bool float16 = status.tile_precision() == v1::TILE_PRECISION_FLOAT16;
  std::vector<std::pair<TileRect, std::vector<uint16_t>>> blocks;
  std::string metas;
  nlohmann::json tiles = nlohmann::json::array();
  for (const v1::TilePixels& t : response.tiles()) {
    const TileRect rect = wire::FromProto(t.rect());
    TileRect d;
    absl::StatusOr<std::vector<uint16_t>> halves =
        DecimateTile(rect, t.rgba(), float16, width, height, display, &d);
    if (!halves.ok()) {
      spdlog::warn("event=dashboard_bad_tile job={} error=\"{}\"", options_.job_id,
                   std::string(halves.status().message()));
      continue;
    }
    nlohmann::json meta = TileMeta(rect, d, t.worker_id(), t.render_micros());
    absl::StrAppend(&metas, metas.empty() ? "" : ",", meta.dump());
    meta["rgba"] = Base64Halves(*halves);
    tiles.push_back(std::move(meta));
    blocks.emplace_back(d, *std::move(halves));
  }
  MutexLock lock(&mu_);
  for (const auto& [d, halves] : blocks) PaintLocked(d, halves);
  if (!metas.empty()) {
    absl::StrAppend(&tile_meta_json_, tile_meta_json_.empty() ? "" : ",", metas);
    PushLocked({std::make_shared<const std::string>(
                    SseEvent("tiles", nlohmann::json{{"tiles", std::move(tiles)}}.dump())),
                nullptr, false});
  }
  status_ = status;
  Event event;
  StatusEventsLocked(&event, "status");
  PushLocked(std::move(event));
}

bool JobHub::Watch(v1::RenderService::Stub& stub, grpc::Status* status) {
  grpc::ClientContext context;
  if (!options_.token.empty()) context.AddMetadata("authorization", "Bearer " + options_.token);
  {
    MutexLock lock(&mu_);
    if (stopping_) return false;
    context_ = &context;
  }
  v1::WatchJobRequest request;
  request.set_job_id(options_.job_id);
  request.set_include_tiles(true);
  request.set_replay_tiles(true);
  request.set_interval_ms(200);  // WatchJob's default: 5 updates a second per page.
  std::unique_ptr<grpc::ClientReader<v1::WatchJobResponse>> reader =
      stub.WatchJob(&context, request);
  v1::WatchJobResponse response;
  bool terminal = false;
  while (reader->Read(&response)) {
    Apply(response);
    terminal = IsTerminal(response.status().state());
  }
  *status = reader->Finish();
  MutexLock lock(&mu_);
  context_ = nullptr;
  return terminal;
}

void JobHub::Run() {
  auto stub = v1::RenderService::NewStub(options_.channel);
  absl::Duration backoff = absl::Milliseconds(250);
  while (true) {
    grpc::Status status;
    if (Watch(*stub, &status)) break;
    {
      MutexLock lock(&mu_);
      if (stopping_) return;
    }
    switch (status.error_code()) {
      case grpc::StatusCode::NOT_FOUND:
      case grpc::StatusCode::PERMISSION_DENIED:
      case grpc::StatusCode::UNAUTHENTICATED:
      case grpc::StatusCode::INVALID_ARGUMENT: {
        const std::string data = nlohmann::json{{"error", status.error_message()}}.dump();
        PublishEnd("watch_error", data, data);
        return;
      }
      default:
        break;  // Unavailable (a restart, a drain): watch again; the replay fills the picture.
    }
    MutexLock lock(&mu_);
    const absl::Time until = absl::Now() + backoff;
    while (!stopping_ && !cv_.WaitWithTimeout(&mu_, until - absl::Now())) {
    }
    if (stopping_) return;
    backoff = std::min(backoff * 2, absl::Seconds(5));
  }
  v1::JobStatus final_status;
  {
    MutexLock lock(&mu_);
    final_status = status_;
  }
  if (final_status.state() == v1::JOB_STATE_COMPLETED) FinishCompleted(*stub);
  PublishEnd("end", JobJson(final_status, false), JobJson(final_status, true));
}

// A completed job's stored tiles are dropped once its image is written, so a watcher that came
// late (or after a restart) has only part of the picture: the rest comes from the image file.
void JobHub::FinishCompleted(v1::RenderService::Stub& stub) {
  Image image;
  DisplaySize display;
  v1::ImageFormat format;
  {
    MutexLock lock(&mu_);
    if (covered_count_ == display_.pixel_count()) return;
    display = display_;
    format = status_.format();
  }
  grpc::ClientContext context;
  if (!options_.token.empty()) context.AddMetadata("authorization", "Bearer " + options_.token);
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(2));
  v1::FetchImageRequest request;
  request.set_job_id(options_.job_id);
  auto reader = stub.FetchImage(&context, request);
  std::string bytes;
  v1::FetchImageResponse chunk;
  while (reader->Read(&chunk)) bytes += chunk.data();
  const grpc::Status fetched = reader->Finish();
  absl::StatusOr<ImageFormat> parsed = wire::FromProto(format);
  if (!fetched.ok() || !parsed.ok()) {
    spdlog::warn("event=dashboard_image_error job={} error=\"{}\"", options_.job_id,
                 fetched.error_message());
    return;
  }
  const std::filesystem::path file =
      options_.scratch_dir / absl::StrCat(options_.job_id, "-", reinterpret_cast<uintptr_t>(this),
                                          ImageFormatExtension(*parsed));
  {
    std::ofstream out(file, std::ios::binary);
    out.write(bytes.data(), std::streamsize(bytes.size()));
  }
  absl::StatusOr<Image> decoded = ReadImage(file);
  std::error_code ec;
  std::filesystem::remove(file, ec);
  if (!decoded.ok()) {
    spdlog::warn("event=dashboard_image_error job={} error=\"{}\"", options_.job_id,
                 std::string(decoded.status().message()));
    return;
  }
  const std::vector<uint16_t> halves = DecimateImage(*decoded, display);
  const TileRect whole{0, 0, decoded->width, decoded->height};
  const TileRect d{0, 0, display.width, display.height};
  nlohmann::json meta = TileMeta(whole, d, "", 0);
  MutexLock lock(&mu_);
  if (decoded->width != width_ || decoded->height != height_) return;
  absl::StrAppend(&tile_meta_json_, tile_meta_json_.empty() ? "" : ",", meta.dump());
  PaintLocked(d, halves);
  meta["rgba"] = Base64Halves(halves);
  PushLocked({std::make_shared<const std::string>(SseEvent(
                  "tiles", nlohmann::json{{"tiles", nlohmann::json::array({meta})}}.dump())),
              nullptr, false});
}

void JobHub::PublishEnd(const std::string& name, const std::string& data,
                        const std::string& actor_data) {
  MutexLock lock(&mu_);
  Event event{std::make_shared<const std::string>(SseEvent(name.c_str(), data)),
              std::make_shared<const std::string>(SseEvent(name.c_str(), actor_data)), true};
  ended_ = true;
  end_event_ = event;
  PushLocked(std::move(event));
}

}  // namespace tilecast::server::web
