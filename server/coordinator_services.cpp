// The coordinator's gRPC services: thin final classes that validate, call Coordinator::Impl and
// finish. Streams are reactors; no reaction blocks (file chunks are small local reads/writes).
#include <spdlog/spdlog.h>

#include <fstream>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/wire/wire.h"
#include "server/coordinator_impl.h"

namespace tilecast::server {
namespace {

namespace fs = std::filesystem;

grpc::ServerUnaryReactor* FinishUnary(grpc::CallbackServerContext* context,
                                      const absl::Status& status) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(wire::ToGrpcStatus(status));
  return reactor;
}

// A stream refused before it began (no or a wrong credential): finishes at once.
template <typename Reactor>
class Refused final : public Reactor {
 public:
  explicit Refused(const absl::Status& status) { this->Finish(wire::ToGrpcStatus(status)); }
  void OnDone() override { delete this; }
};

// Streams a local file in 1 MiB chunks (FetchImage, FetchBlob), from byte `offset` on (a fetch
// resumed after a broken stream). `Response` has data and size_bytes; `first` is applied to the
// first message, which also carries the whole file's size whatever the offset (the first
// message is sent even when no bytes are left, so the client learns the size and format).
// Every chunk counts in the coordinator's bytes_sent.
template <typename Response>
class FileStreamer final : public grpc::ServerWriteReactor<Response> {
 public:
  FileStreamer(Coordinator::Impl* impl, const absl::StatusOr<fs::path>& path,
               std::function<void(Response*)> first, int64_t offset = 0)
      : impl_(impl), first_(std::move(first)) {
    if (!path.ok()) {
      this->Finish(wire::ToGrpcStatus(path.status()));
      return;
    }
    in_.open(*path, std::ios::binary);
    std::error_code ec;
    size_ = int64_t(fs::file_size(*path, ec));
    if (!in_ || ec) {
      this->Finish(grpc::Status(grpc::StatusCode::INTERNAL, "stored file is unreadable"));
      return;
    }
    if (offset < 0 || offset > size_) {
      this->Finish(wire::ToGrpcStatus(absl::OutOfRangeError(
          absl::StrCat("offset: ", offset, " is outside the file's 0..", size_, " bytes"))));
      return;
    }
    if (offset > 0 && !in_.seekg(offset)) {
      this->Finish(grpc::Status(grpc::StatusCode::INTERNAL, "stored file is unreadable"));
      return;
    }
    sent_ = offset;
    WriteNext();
  }

 private:
  void WriteNext() {
    out_.Clear();
    if (first_) {
      first_(&out_);
      first_ = nullptr;
      out_.set_size_bytes(size_);
    } else if (sent_ >= size_) {
      this->Finish(grpc::Status::OK);
      return;
    }
    const int64_t n = std::min<int64_t>(rpc::kChunkBytes, size_ - sent_);
    std::string* data = out_.mutable_data();
    data->resize(size_t(n));
    in_.read(data->data(), n);
    if (in_.gcount() != n) {
      this->Finish(grpc::Status(grpc::StatusCode::DATA_LOSS, "stored file shrank while read"));
      return;
    }
    sent_ += n;
    impl_->CountBytesSent(n);
    this->StartWrite(&out_);
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      this->Finish(grpc::Status(grpc::StatusCode::CANCELLED, "client went away"));
      return;
    }
    WriteNext();
  }
  void OnDone() override { delete this; }

  Coordinator::Impl* const impl_;
  std::function<void(Response*)> first_;
  std::ifstream in_;
  int64_t size_ = 0;
  int64_t sent_ = 0;
  Response out_;
};

// UploadBlob: chunks go to a temp file and into a running SHA-256 (at most 1 MiB of hashing per
// reaction); at the end the digest is compared and the file moved into the store.
class UploadReader final : public grpc::ServerReadReactor<v1::UploadBlobRequest> {
 public:
  UploadReader(Coordinator::Impl* impl, Principal caller, v1::UploadBlobResponse* response)
      : impl_(impl), caller_(std::move(caller)), response_(response) {
    StartRead(&in_);
  }

 private:
  void OnReadDone(bool ok) override {
    if (!ok) {  // Client half-closed: the upload is complete.
      if (!started_) return Fail(absl::InvalidArgumentError("digest: no message received"));
      out_.close();
      bool stored = false;
      // The hash was computed chunk by chunk; committing is a size check and a rename.
      absl::Status s =
          impl_->CommitUpload(caller_, temp_, digest_, hash_.HexDigest(), size_, &stored);
      temp_.clear();
      response_->set_digest(digest_);
      response_->set_stored(stored);
      if (s.ok()) {
        spdlog::info("event=file_uploaded digest={} bytes={} stored={}", digest_.substr(0, 12),
                     size_, stored);
      }
      Finish(wire::ToGrpcStatus(s));
      return;
    }
    impl_->CountBytesReceived(int64_t(in_.data().size()));  // Also what is refused below.
    if (!started_) {
      started_ = true;
      digest_ = in_.digest();
      size_ = in_.size_bytes();
      if (absl::Status s = impl_->CheckUpload(digest_, size_); !s.ok()) return Fail(s);
      temp_ = impl_->NewUploadPath();
      out_.open(temp_, std::ios::binary | std::ios::trunc);
      if (!out_) return Fail(absl::InternalError("cannot create the upload file"));
    }
    received_ += int64_t(in_.data().size());
    if (in_.data().size() > size_t(rpc::kChunkBytes) || received_ > size_) {
      return Fail(absl::InvalidArgumentError(
          absl::StrCat("data: more bytes than size_bytes (", size_, ") or a chunk over 1 MiB")));
    }
    out_.write(in_.data().data(), std::streamsize(in_.data().size()));
    if (!out_) return Fail(absl::ResourceExhaustedError("coordinator disk full"));
    hash_.Update(in_.data().data(), in_.data().size());
    StartRead(&in_);
  }
  void Fail(const absl::Status& status) {
    if (out_.is_open()) out_.close();
    Finish(wire::ToGrpcStatus(status));
  }
  void OnDone() override {
    if (!temp_.empty()) {
      std::error_code ec;
      fs::remove(temp_, ec);
    }
    delete this;
  }

  Coordinator::Impl* impl_;
  const Principal caller_;
  v1::UploadBlobResponse* response_;
  v1::UploadBlobRequest in_;
  bool started_ = false;
  std::string digest_;
  int64_t size_ = 0;
  int64_t received_ = 0;
  fs::path temp_;
  std::ofstream out_;
  rpc::Sha256 hash_;  // Of the bytes received so far.
};

}  // namespace

// ---- WorkerConn ---------------------------------------------------------------------------

WorkerConn::WorkerConn(Coordinator::Impl* impl, grpc::CallbackServerContext* context)
    : impl_(impl), peer_(context->peer()) {}

WorkerConn* WorkerConn::Start(Coordinator::Impl* impl, grpc::CallbackServerContext* context) {
  std::shared_ptr<WorkerConn> conn(new WorkerConn(impl, context));
  conn->self_ = conn;  // Before the first read, whose callback may run on another thread.
  conn->StartRead(&conn->in_);
  return conn.get();
}

void WorkerConn::OnReadDone(bool ok) {
  if (!ok) {
    impl_->OnWorkerGone(this, "stream closed", /*stream_done=*/false);
    Close(grpc::Status::OK);
    return;
  }
  impl_->OnWorkerMessage(this, in_);
  {
    MutexLock lock(&mu_);
    if (finished_) return;
  }
  StartRead(&in_);
}

void WorkerConn::Send(v1::AttachResponse message) {
  mu_.Lock();
  if (finished_ || finish_pending_) {
    mu_.Unlock();
    return;
  }
  outbox_.push_back(std::move(message));
  if (writing_) {
    mu_.Unlock();
    return;
  }
  StartNextWriteAndUnlock();
}

void WorkerConn::StartNextWriteAndUnlock() {
  // Merge queued assignments into one message: fewer, larger writes at high tile rates.
  out_ = std::move(outbox_.front());
  outbox_.pop_front();
  while (out_.has_assignments() && !outbox_.empty() && outbox_.front().has_assignments()) {
    auto* dst = out_.mutable_assignments();
    auto* src = outbox_.front().mutable_assignments();
    for (auto& j : *src->mutable_jobs()) *dst->add_jobs() = std::move(j);
    for (auto& t : *src->mutable_tiles()) *dst->add_tiles() = std::move(t);
    outbox_.pop_front();
  }
  writing_ = true;
  // out_ is not touched again until OnWriteDone clears writing_.
  v1::AttachResponse* out = &out_;
  mu_.Unlock();
  StartWrite(out);
}

void WorkerConn::OnWriteDone(bool ok) {
  mu_.Lock();
  writing_ = false;
  if (ok && !outbox_.empty() && !finished_) {
    StartNextWriteAndUnlock();
    return;
  }
  if (finish_pending_ && !finished_) {
    finished_ = true;
    const grpc::Status status = finish_status_;
    mu_.Unlock();
    Finish(status);
    return;
  }
  mu_.Unlock();
}

void WorkerConn::Close(const grpc::Status& status) {
  {
    MutexLock lock(&mu_);
    if (finished_ || finish_pending_) return;
    outbox_.clear();
    if (writing_) {  // Finish after the write in flight completes.
      finish_pending_ = true;
      finish_status_ = status;
      return;
    }
    finished_ = true;
  }
  Finish(status);
}

void WorkerConn::OnCancel() {
  impl_->OnWorkerGone(this, "stream cancelled", /*stream_done=*/false);
  Close(grpc::Status::CANCELLED);
}

void WorkerConn::OnDone() {
  impl_->OnWorkerGone(this, "stream done", /*stream_done=*/true);
  self_.reset();  // May delete this; the coordinator holds no other reference by now.
}

// ---- Watcher ------------------------------------------------------------------------------

Watcher::Watcher(Coordinator::Impl* impl, JobNumber job_number, bool tiles, bool replay_tiles,
                 absl::Duration every)
    : job(job_number),
      include_tiles(tiles),
      replay(tiles && replay_tiles),
      interval(every),
      impl_(impl) {
  replay_pending_ = replay;
}

std::shared_ptr<Watcher> Watcher::Create(Coordinator::Impl* impl, JobNumber job, bool include_tiles,
                                         bool replay, absl::Duration interval) {
  std::shared_ptr<Watcher> watcher(new Watcher(impl, job, include_tiles, replay, interval));
  watcher->self_ = watcher;
  return watcher;
}

void Watcher::AddTile(const TileRect& rect, const std::string& rgba, const std::string& worker_id,
                      int64_t render_micros) {
  MutexLock lock(&mu_);
  constexpr size_t kMaxPreviewBytes = 4 << 20;
  if (finished_ || rgba.size() > kMaxPreviewBytes) return;
  while (!preview_.empty() && preview_bytes_ + rgba.size() > kMaxPreviewBytes) {
    preview_bytes_ -= preview_.front().rgba().size();
    preview_.erase(preview_.begin());  // A slow client loses the oldest preview tiles.
  }
  v1::TilePixels& t = preview_.emplace_back();
  *t.mutable_rect() = wire::ToProto(rect);
  t.set_rgba(rgba);
  t.set_worker_id(worker_id);
  t.set_render_micros(render_micros);
  preview_bytes_ += rgba.size();
}

bool Watcher::Offer(const v1::JobStatus& status, bool terminal) {
  constexpr int64_t kMaxReplayBytes = 4 << 20;
  v1::WatchJobResponse* out = nullptr;
  std::vector<v1::TilePixels> page;
  int32_t last_replayed = -1;
  bool more = false;
  {
    MutexLock lock(&mu_);
    if (finished_ || terminal_sent_) return true;
    if (writing_) return false;
    if (terminal) replay_pending_ = false;
    last_replayed = replay_after_;
  }
  // Offers come from the ticker alone, so no other Offer moves the replay meanwhile.
  if (!terminal && ReplayPending()) {
    absl::StatusOr<bool> read =
        impl_->ReadTilePage(job, last_replayed, kMaxReplayBytes,
                            [&](int32_t index, const TileRect& rect, std::string_view worker_id,
                                std::string_view pixels) {
                              v1::TilePixels& t = page.emplace_back();
                              *t.mutable_rect() = wire::ToProto(rect);
                              t.set_rgba(std::string(pixels));
                              t.set_worker_id(std::string(worker_id));
                              last_replayed = index;
                            });
    if (read.ok()) {
      more = *read;
    } else {
      spdlog::warn("event=watch_replay_error error=\"{}\"", std::string(read.status().message()));
    }
  }
  {
    MutexLock lock(&mu_);
    if (finished_ || terminal_sent_) return true;
    if (writing_) return false;
    out_.Clear();
    *out_.mutable_status() = status;
    if (replay_pending_) {
      for (auto& t : page) *out_.add_tiles() = std::move(t);
      replay_after_ = last_replayed;
      replay_pending_ = more;
    }
    for (auto& t : preview_) *out_.add_tiles() = std::move(t);
    preview_.clear();
    preview_bytes_ = 0;
    writing_ = true;
    terminal_sent_ = terminal;
    out = &out_;  // Not touched again until OnWriteDone clears writing_.
  }
  StartWrite(out);
  return true;
}

bool Watcher::ReplayPending() {
  MutexLock lock(&mu_);
  return replay_pending_;
}

void Watcher::Fail(const grpc::Status& status) {
  {
    MutexLock lock(&mu_);
    finished_ = true;
  }
  Finish(status);
}

void Watcher::OnWriteDone(bool ok) {
  bool cancelled = false;
  {
    MutexLock lock(&mu_);
    writing_ = false;
    if (finished_) return;
    cancelled = cancelled_ || !ok;
    if (!cancelled && !terminal_sent_) return;
    finished_ = true;
  }
  Finish(cancelled ? grpc::Status::CANCELLED : grpc::Status::OK);
}

void Watcher::OnCancel() {
  {
    MutexLock lock(&mu_);
    cancelled_ = true;
    // A write in flight finishes in OnWriteDone. It may still succeed (the cancel can arrive
    // while its completion is queued), so OnWriteDone reads cancelled_ rather than trusting ok:
    // waiting for a failing next write could wait forever, as no further write may be offered.
    if (finished_ || writing_) return;
    finished_ = true;
  }
  Finish(grpc::Status::CANCELLED);
}

void Watcher::OnDone() {
  impl_->RemoveWatcher(this);
  self_.reset();  // May delete this.
}

namespace {

// Viewers (server/auth.h) watch; they upload nothing and submit nothing.
absl::StatusOr<Principal> MayWrite(absl::StatusOr<Principal> caller, const char* rpc) {
  if (caller.ok() && caller->read_only()) {
    return absl::PermissionDeniedError(absl::StrCat(
        rpc, ": user \"", caller->name, "\" is a viewer and may not upload files or submit jobs"));
  }
  return caller;
}

}  // namespace

// ---- RenderService ------------------------------------------------------------------------

grpc::ServerUnaryReactor* RenderServiceImpl::FindMissingBlobs(
    grpc::CallbackServerContext* context, const v1::FindMissingBlobsRequest* request,
    v1::FindMissingBlobsResponse* response) {
  absl::StatusOr<Principal> caller =
      MayWrite(impl_->Authenticate(*context, Api::kClient), "FindMissingBlobs");
  if (!caller.ok()) return FinishUnary(context, caller.status());
  return FinishUnary(context, impl_->FindMissingBlobs(*caller, *request, response));
}

grpc::ServerReadReactor<v1::UploadBlobRequest>* RenderServiceImpl::UploadBlob(
    grpc::CallbackServerContext* context, v1::UploadBlobResponse* response) {
  absl::StatusOr<Principal> caller =
      MayWrite(impl_->Authenticate(*context, Api::kClient), "UploadBlob");
  if (!caller.ok())
    return new Refused<grpc::ServerReadReactor<v1::UploadBlobRequest>>(caller.status());
  return new UploadReader(impl_, *std::move(caller), response);
}

grpc::ServerUnaryReactor* RenderServiceImpl::SubmitJob(grpc::CallbackServerContext* context,
                                                       const v1::SubmitJobRequest* request,
                                                       v1::SubmitJobResponse* response) {
  absl::StatusOr<Principal> caller =
      MayWrite(impl_->Authenticate(*context, Api::kClient), "SubmitJob");
  if (!caller.ok()) return FinishUnary(context, caller.status());
  absl::Status s;
  try {
    s = impl_->SubmitJob(*caller, *request, response);
  } catch (const std::bad_alloc&) {
    // gRPC would answer an escaped exception with UNKNOWN/UNIMPLEMENTED and no message.
    response->Clear();
    s = absl::ResourceExhaustedError(
        "memory: the coordinator ran out of memory accepting the job; lower "
        "--memory-budget-mb below the memory it may use");
  }
  if (!s.ok())
    spdlog::info("event=submit_rejected code={} error=\"{}\"", int(s.code()),
                 std::string(s.message()));
  return FinishUnary(context, s);
}

grpc::ServerWriteReactor<v1::WatchJobResponse>* RenderServiceImpl::WatchJob(
    grpc::CallbackServerContext* context, const v1::WatchJobRequest* request) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  if (!caller.ok())
    return new Refused<grpc::ServerWriteReactor<v1::WatchJobResponse>>(caller.status());
  JobNumber number = 0;
  const bool found = impl_->HasJob(*caller, request->job_id(), &number);
  const int ms = request->interval_ms() == 0 ? 200 : std::clamp(request->interval_ms(), 20, 10000);
  std::shared_ptr<Watcher> watcher = Watcher::Create(
      impl_, number, request->include_tiles(), request->replay_tiles(), absl::Milliseconds(ms));
  if (!found) {
    watcher->Fail(grpc::Status(grpc::StatusCode::NOT_FOUND,
                               absl::StrCat("job_id: no job \"", request->job_id(), "\"")));
  } else if (absl::Status s = impl_->AddWatcher(watcher); !s.ok()) {
    watcher->Fail(wire::ToGrpcStatus(s));
  }
  return watcher.get();
}

grpc::ServerUnaryReactor* RenderServiceImpl::GetJob(grpc::CallbackServerContext* context,
                                                    const v1::GetJobRequest* request,
                                                    v1::GetJobResponse* response) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  if (!caller.ok()) return FinishUnary(context, caller.status());
  return FinishUnary(context, impl_->GetJob(*caller, *request, response));
}

grpc::ServerUnaryReactor* RenderServiceImpl::ListJobs(grpc::CallbackServerContext* context,
                                                      const v1::ListJobsRequest* request,
                                                      v1::ListJobsResponse* response) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  if (!caller.ok()) return FinishUnary(context, caller.status());
  return FinishUnary(context, impl_->ListJobs(*caller, *request, response));
}

grpc::ServerUnaryReactor* RenderServiceImpl::CancelJob(grpc::CallbackServerContext* context,
                                                       const v1::CancelJobRequest* request,
                                                       v1::CancelJobResponse* response) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  if (!caller.ok()) return FinishUnary(context, caller.status());
  absl::Status s = impl_->CancelJob(*caller, *request, response);
  if (s.ok()) spdlog::info("event=job_cancel_requested job={}", request->job_id());
  return FinishUnary(context, s);
}

grpc::ServerUnaryReactor* RenderServiceImpl::SetJobPriority(
    grpc::CallbackServerContext* context, const v1::SetJobPriorityRequest* request,
    v1::SetJobPriorityResponse* response) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  if (!caller.ok()) return FinishUnary(context, caller.status());
  absl::Status s = impl_->SetJobPriority(*caller, *request, response);
  if (s.ok()) {
    spdlog::info("event=job_priority_set job={} priority={}", request->job_id(),
                 request->priority());
  }
  return FinishUnary(context, s);
}

grpc::ServerWriteReactor<v1::FetchImageResponse>* RenderServiceImpl::FetchImage(
    grpc::CallbackServerContext* context, const v1::FetchImageRequest* request) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  v1::ImageFormat format = v1::IMAGE_FORMAT_UNSPECIFIED;
  absl::StatusOr<fs::path> path =
      caller.ok() ? impl_->ImagePath(*caller, request->job_id(), &format) : caller.status();
  return new FileStreamer<v1::FetchImageResponse>(
      impl_, path, [format](v1::FetchImageResponse* r) { r->set_format(format); },
      request->offset());
}

grpc::ServerUnaryReactor* RenderServiceImpl::ListWorkers(grpc::CallbackServerContext* context,
                                                         const v1::ListWorkersRequest* /*req*/,
                                                         v1::ListWorkersResponse* response) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kClient);
  if (!caller.ok()) return FinishUnary(context, caller.status());
  return FinishUnary(context, impl_->ListWorkers(response));
}

// ---- WorkerService ------------------------------------------------------------------------

grpc::ServerBidiReactor<v1::AttachRequest, v1::AttachResponse>* WorkerServiceImpl::Attach(
    grpc::CallbackServerContext* context) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kWorker);
  if (!caller.ok()) {
    return new Refused<grpc::ServerBidiReactor<v1::AttachRequest, v1::AttachResponse>>(
        caller.status());
  }
  return WorkerConn::Start(impl_, context);
}

grpc::ServerWriteReactor<v1::FetchBlobResponse>* WorkerServiceImpl::FetchBlob(
    grpc::CallbackServerContext* context, const v1::FetchBlobRequest* request) {
  absl::StatusOr<Principal> caller = impl_->Authenticate(*context, Api::kWorker);
  absl::StatusOr<fs::path> path =
      caller.ok() ? impl_->BlobPath(request->digest(), context->peer()) : caller.status();
  if (path.ok()) impl_->CountFileServed();
  return new FileStreamer<v1::FetchBlobResponse>(impl_, path, [](v1::FetchBlobResponse*) {});
}

}  // namespace tilecast::server
