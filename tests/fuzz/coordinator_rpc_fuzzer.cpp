// Fuzzes the coordinator's request validation and handling through its real gRPC services: one
// Coordinator per process (127.0.0.1 port 0, driven over its in-process channel), and each input
// is one call. The first byte picks the RPC; the rest is its request (unparsable bytes are
// skipped: gRPC rejects them before the coordinator sees them). The client-streaming and bidi
// calls (UploadBlob, Attach) take a sequence of messages, each framed as a 2-byte little-endian
// length and that many bytes. Every call must end with a status within its deadline; UNKNOWN
// (an escaped exception) and, for unary calls, DEADLINE_EXCEEDED (a hang) are findings.
#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "common/rpc/digest.h"
#include "server/coordinator.h"
#include "tests/fuzz/fuzz_support.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "tilecast/v1/worker_service.grpc.pb.h"

namespace {

namespace v1 = tilecast::v1;

// The file every seed's bundle names: uploaded once at start, so a SubmitJob that passes
// validation gets as far as creating the job. Its SHA-256 is in the seed requests and the dict.
constexpr std::string_view kStandInScene = "{\"stand-in\": true}";
// Jobs left running for Attach inputs to be assigned; older ones are cancelled so that the
// coordinator's job limit is never what every later SubmitJob runs into.
constexpr size_t kLiveJobs = 4;
constexpr int kMaxFrames = 8;
constexpr int kMaxReads = 64;

struct Fixture {
  std::unique_ptr<tilecast::server::Coordinator> coordinator;
  std::unique_ptr<v1::RenderService::Stub> render;
  std::unique_ptr<v1::WorkerService::Stub> worker;
  std::deque<std::string> live_jobs;
};

void SetDeadline(grpc::ClientContext* context) {
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
}

void Upload(v1::RenderService::Stub& render, std::string_view bytes) {
  grpc::ClientContext context;
  SetDeadline(&context);
  v1::UploadBlobResponse response;
  auto writer = render.UploadBlob(&context, &response);
  v1::UploadBlobRequest chunk;
  chunk.set_digest(tilecast::rpc::Sha256Hex(bytes));
  chunk.set_size_bytes(int64_t(bytes.size()));
  chunk.set_data(std::string(bytes));
  writer->Write(chunk);
  writer->WritesDone();
  const grpc::Status status = writer->Finish();
  if (!status.ok()) {
    std::fprintf(stderr, "fuzz: uploading the stand-in scene failed: %s\n",
                 status.error_message().c_str());
    std::abort();
  }
}

Fixture& GetFixture() {
  static Fixture* fixture = [] {
    auto* created = new Fixture;  // Never destroyed: its threads outlive any input.
    tilecast::server::CoordinatorOptions options;
    options.listen = "127.0.0.1:0";
    // Requests arrive over the in-process channel; what is fuzzed is their validation and
    // handling, with every caller an admin (authentication has its own tests).
    options.tls.insecure_plaintext = true;
    options.no_auth = true;
    options.data_dir = tilecast::fuzz::ScratchDir() / "coordinator";
    // Small limits keep a valid job's framebuffer and tile list cheap; the checks are the same.
    options.max_image_pixels = int64_t(1) << 16;
    options.max_tile_pixels = int64_t(1) << 14;
    options.max_tiles_per_job = int64_t(1) << 12;
    options.max_bundle_bytes = int64_t(1) << 20;
    absl::StatusOr<std::unique_ptr<tilecast::server::Coordinator>> started =
        tilecast::server::Coordinator::Start(options);
    if (!started.ok()) {
      std::fprintf(stderr, "fuzz: coordinator did not start: %s\n",
                   std::string(started.status().message()).c_str());
      std::abort();
    }
    created->coordinator = std::move(*started);
    const std::shared_ptr<grpc::Channel> channel = created->coordinator->InProcessChannel();
    created->render = v1::RenderService::NewStub(channel);
    created->worker = v1::WorkerService::NewStub(channel);
    Upload(*created->render, kStandInScene);
    return created;
  }();
  return *fixture;
}

// TILECAST_FUZZ_VERBOSE=1 prints every call's answer: how to see what a seed reaches.
void Report(const grpc::Status& status, const char* rpc) {
  static const bool verbose = std::getenv("TILECAST_FUZZ_VERBOSE") != nullptr;
  if (verbose) {
    std::fprintf(stderr, "fuzz: %s -> %d %s\n", rpc, int(status.error_code()),
                 status.error_message().c_str());
  }
}

void CheckUnary(const grpc::Status& status, const char* rpc) {
  Report(status, rpc);
  TILECAST_FUZZ_CHECK(status.error_code() != grpc::StatusCode::UNKNOWN &&
                          status.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED,
                      "%s answered %d: %s", rpc, int(status.error_code()),
                      status.error_message().c_str());
}

void CheckStreaming(const grpc::Status& status, const char* rpc) {
  Report(status, rpc);
  TILECAST_FUZZ_CHECK(status.error_code() != grpc::StatusCode::UNKNOWN, "%s answered UNKNOWN: %s",
                      rpc, status.error_message().c_str());
}

// Splits `bytes` into at most kMaxFrames messages of type Message (see the file comment).
template <typename Message>
std::vector<Message> ParseFrames(std::string_view bytes) {
  std::vector<Message> messages;
  while (bytes.size() >= 2 && int(messages.size()) < kMaxFrames) {
    const size_t length = std::min<size_t>(
        bytes.size() - 2, size_t(uint8_t(bytes[0])) | size_t(uint8_t(bytes[1])) << 8);
    Message message;
    if (message.ParseFromArray(bytes.data() + 2, int(length))) messages.push_back(message);
    bytes.remove_prefix(2 + length);
  }
  return messages;
}

template <typename Request>
bool Parse(std::string_view bytes, Request* request) {
  return request->ParseFromArray(bytes.data(), int(bytes.size()));
}

void SubmitJob(Fixture& fixture, std::string_view bytes) {
  v1::SubmitJobRequest request;
  if (!Parse(bytes, &request)) return;
  grpc::ClientContext context;
  SetDeadline(&context);
  v1::SubmitJobResponse response;
  const grpc::Status status = fixture.render->SubmitJob(&context, request, &response);
  CheckUnary(status, "SubmitJob");
  if (!status.ok()) return;
  TILECAST_FUZZ_CHECK(!response.job_id().empty(), "SubmitJob succeeded without a job id");
  fixture.live_jobs.push_back(response.job_id());
  while (fixture.live_jobs.size() > kLiveJobs) {
    grpc::ClientContext cancel_context;
    SetDeadline(&cancel_context);
    v1::CancelJobRequest cancel;
    cancel.set_job_id(fixture.live_jobs.front());
    v1::CancelJobResponse cancelled;
    CheckUnary(fixture.render->CancelJob(&cancel_context, cancel, &cancelled), "CancelJob");
    fixture.live_jobs.pop_front();
  }
}

// Reads a server stream to its end, or cancels it after `max_reads` messages (a watch of a
// running job never ends by itself).
template <typename Reader, typename Response>
grpc::Status Drain(grpc::ClientContext* context, Reader* reader, Response* response,
                   int max_reads) {
  int reads = 0;
  while (reads < max_reads && reader->Read(response)) ++reads;
  if (reads == max_reads) context->TryCancel();
  return reader->Finish();
}

void Attach(Fixture& fixture, std::string_view bytes) {
  grpc::ClientContext context;
  SetDeadline(&context);
  auto stream = fixture.worker->Attach(&context);
  for (const v1::AttachRequest& message : ParseFrames<v1::AttachRequest>(bytes)) {
    if (!stream->Write(message)) break;
  }
  stream->WritesDone();
  // The coordinator answers a half-close by finishing the stream, tiles it assigned go back.
  v1::AttachResponse response;
  int reads = 0;
  while (reads < kMaxReads && stream->Read(&response)) ++reads;
  if (reads == kMaxReads) context.TryCancel();
  CheckStreaming(stream->Finish(), "Attach");
}

void UploadBlob(Fixture& fixture, std::string_view bytes) {
  grpc::ClientContext context;
  SetDeadline(&context);
  v1::UploadBlobResponse response;
  auto writer = fixture.render->UploadBlob(&context, &response);
  for (const v1::UploadBlobRequest& chunk : ParseFrames<v1::UploadBlobRequest>(bytes)) {
    if (!writer->Write(chunk)) break;
  }
  writer->WritesDone();
  CheckUnary(writer->Finish(), "UploadBlob");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  Fixture& fixture = GetFixture();
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  grpc::ClientContext context;
  SetDeadline(&context);
  switch (data[0] % 11) {
    case 0: {
      v1::FindMissingBlobsRequest request;
      v1::FindMissingBlobsResponse response;
      if (!Parse(bytes, &request)) return 0;
      const grpc::Status status = fixture.render->FindMissingBlobs(&context, request, &response);
      CheckUnary(status, "FindMissingBlobs");
      if (status.ok()) {
        TILECAST_FUZZ_CHECK(response.missing_digests_size() <= request.digests_size(),
                            "more missing digests than asked for");
      }
      break;
    }
    case 1:
      UploadBlob(fixture, bytes);
      break;
    case 2:
      SubmitJob(fixture, bytes);
      break;
    case 3: {
      v1::WatchJobRequest request;
      v1::WatchJobResponse response;
      if (!Parse(bytes, &request)) return 0;
      auto reader = fixture.render->WatchJob(&context, request);
      // Two messages show the first status and one progress push (>= 20 ms apart).
      CheckStreaming(Drain(&context, reader.get(), &response, 2), "WatchJob");
      break;
    }
    case 4: {
      v1::GetJobRequest request;
      v1::GetJobResponse response;
      if (!Parse(bytes, &request)) return 0;
      CheckUnary(fixture.render->GetJob(&context, request, &response), "GetJob");
      break;
    }
    case 5: {
      v1::ListJobsRequest request;
      v1::ListJobsResponse response;
      if (!Parse(bytes, &request)) return 0;
      CheckUnary(fixture.render->ListJobs(&context, request, &response), "ListJobs");
      break;
    }
    case 6: {
      v1::CancelJobRequest request;
      v1::CancelJobResponse response;
      if (!Parse(bytes, &request)) return 0;
      CheckUnary(fixture.render->CancelJob(&context, request, &response), "CancelJob");
      break;
    }
    case 7: {
      v1::FetchImageRequest request;
      v1::FetchImageResponse response;
      if (!Parse(bytes, &request)) return 0;
      auto reader = fixture.render->FetchImage(&context, request);
      CheckStreaming(Drain(&context, reader.get(), &response, kMaxReads), "FetchImage");
      break;
    }
    case 8: {
      v1::ListWorkersRequest request;
      v1::ListWorkersResponse response;
      if (!Parse(bytes, &request)) return 0;
      CheckUnary(fixture.render->ListWorkers(&context, request, &response), "ListWorkers");
      break;
    }
    case 9:
      Attach(fixture, bytes);
      break;
    case 10: {
      v1::FetchBlobRequest request;
      v1::FetchBlobResponse response;
      if (!Parse(bytes, &request)) return 0;
      auto reader = fixture.worker->FetchBlob(&context, request);
      CheckStreaming(Drain(&context, reader.get(), &response, kMaxReads), "FetchBlob");
      break;
    }
  }
  return 0;
}
