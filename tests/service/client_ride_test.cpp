// The client operations (client/client.h) against a scripted fake coordinator on an in-process
// channel: a submission retried after UNAVAILABLE keeps its request_id, a watch reconnects and
// carries on, a fetch resumes at its offset and leaves no partial file, ListJobs follows the
// page tokens, and what is not retried (DRAINING, NOT_FOUND after a reconnect) fails at once.
// No network, no coordinator.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "client/client.h"
#include "common/wire/wire.h"
#include "tilecast/v1/render_service.grpc.pb.h"

namespace tilecast::client {
namespace {

namespace fs = std::filesystem;

grpc::Status Unavailable(const std::string& message) {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE, message);
}

// Each rpc follows a script of failures set by the test; everything is recorded.
class FakeCoordinator final : public v1::RenderService::Service {
 public:
  // Inputs.
  int submit_failures = 0;  // SubmitJob answers UNAVAILABLE this many times first.
  bool draining = false;
  int watch_breaks = 0;     // WatchJob sends one RUNNING snapshot, then breaks, this often.
  bool forget_job = false;  // After the first break, the job is NOT_FOUND.
  int fetch_breaks = 0;     // FetchImage sends one chunk, then breaks, this often.
  int64_t fetch_chunk = 1000;
  bool ignore_offset = false;
  std::string image = std::string(4500, 'x');
  int job_pages = 1;  // ListJobs: this many pages of two jobs.

  // Records.
  absl::Mutex mu;
  std::vector<std::string> request_ids;
  int find_missing_calls = 0;
  int watch_calls = 0;
  std::vector<int64_t> fetch_offsets;
  std::vector<std::pair<int, std::string>> list_requests;  // page_size, page_token.

  grpc::Status FindMissingBlobs(grpc::ServerContext*, const v1::FindMissingBlobsRequest*,
                                v1::FindMissingBlobsResponse*) override {
    absl::MutexLock lock(&mu);
    ++find_missing_calls;
    return grpc::Status::OK;  // Nothing missing: no uploads.
  }
  grpc::Status SubmitJob(grpc::ServerContext*, const v1::SubmitJobRequest* request,
                         v1::SubmitJobResponse* response) override {
    absl::MutexLock lock(&mu);
    request_ids.push_back(request->request_id());
    if (draining) {
      return wire::ToGrpcStatus(wire::WithReason(
          absl::UnavailableError("coordinator is draining; submit to another coordinator"),
          wire::kReasonDraining));
    }
    if (int(request_ids.size()) <= submit_failures) return Unavailable("Socket closed");
    response->set_job_id("job-1");
    *response->mutable_status()->mutable_settings() = request->settings();
    return grpc::Status::OK;
  }
  grpc::Status WatchJob(grpc::ServerContext*, const v1::WatchJobRequest* request,
                        grpc::ServerWriter<v1::WatchJobResponse>* writer) override {
    int call = 0;
    {
      absl::MutexLock lock(&mu);
      call = ++watch_calls;
    }
    if (forget_job && call > 1) {
      return grpc::Status(grpc::StatusCode::NOT_FOUND,
                          absl::StrCat("job_id: no job \"", request->job_id(), "\""));
    }
    v1::WatchJobResponse m;
    m.mutable_status()->set_job_id(request->job_id());
    m.mutable_status()->set_tiles_total(10);
    m.mutable_status()->set_state(v1::JOB_STATE_RUNNING);
    m.mutable_status()->set_tiles_done(call);
    writer->Write(m);
    if (call <= watch_breaks) return Unavailable("Socket closed");
    m.mutable_status()->set_state(v1::JOB_STATE_COMPLETED);
    m.mutable_status()->set_tiles_done(10);
    writer->Write(m);
    return grpc::Status::OK;
  }
  grpc::Status FetchImage(grpc::ServerContext*, const v1::FetchImageRequest* request,
                          grpc::ServerWriter<v1::FetchImageResponse>* writer) override {
    int call = 0;
    {
      absl::MutexLock lock(&mu);
      fetch_offsets.push_back(request->offset());
      call = int(fetch_offsets.size());
    }
    int64_t at = ignore_offset ? 0 : request->offset();
    bool first = true;
    while (at < int64_t(image.size()) || first) {
      v1::FetchImageResponse chunk;
      if (first) {
        chunk.set_format(v1::IMAGE_FORMAT_EXR);
        chunk.set_size_bytes(int64_t(image.size()));
      }
      const int64_t n = std::min<int64_t>(fetch_chunk, int64_t(image.size()) - at);
      chunk.set_data(image.substr(size_t(at), size_t(n)));
      writer->Write(chunk);
      at += n;
      if (call <= fetch_breaks) return Unavailable("Socket closed");
      first = false;
    }
    return grpc::Status::OK;
  }
  grpc::Status ListJobs(grpc::ServerContext*, const v1::ListJobsRequest* request,
                        v1::ListJobsResponse* response) override {
    absl::MutexLock lock(&mu);
    list_requests.emplace_back(request->page_size(), request->page_token());
    const int page = request->page_token().empty() ? 0 : std::stoi(request->page_token());
    for (int i = 0; i < 2; ++i) {
      v1::JobStatus* job = response->add_jobs();
      job->set_job_id(absl::StrCat("job-p", page, "-", i));
      job->set_state(v1::JOB_STATE_COMPLETED);
    }
    if (page + 1 < job_pages) response->set_next_page_token(std::to_string(page + 1));
    return grpc::Status::OK;
  }
};

class ClientRideTest : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder builder;
    builder.RegisterService(&fake_);
    server_ = builder.BuildAndStart();
    call_.coordinator = "fake:1";
    call_.channel = server_->InProcessChannel(grpc::ChannelArguments());
    call_.rpc_timeout = absl::Seconds(5);
    call_.wait_timeout = absl::Seconds(20);
    call_.retry.first_delay = absl::Milliseconds(1);
    call_.retry.max_delay = absl::Milliseconds(4);
    call_.retry.timeout = absl::Seconds(5);
    call_.on_retry = [this](const absl::Status& s, absl::Duration) {
      retries_.push_back(std::string(s.message()));
    };
    dir_ = fs::temp_directory_path() /
           absl::StrCat("tilecast-client-ride-", getpid(), "-", absl::ToUnixMicros(absl::Now()));
    fs::create_directories(dir_);
    std::ofstream(dir_ / "scene.json") << R"({
  "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "vfov_deg": 45},
  "image": {"width": 8, "height": 8},
  "render": {"spp": 1, "max_depth": 1},
  "materials": {"m": {"diffuse": 0.5}},
  "lights": [{"type": "point", "position": [0, 4, 4], "intensity": 10}],
  "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "m"}]
})";
  }
  void TearDown() override {
    server_->Shutdown();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  JobRequest Request() {
    JobRequest r;
    r.scene = dir_ / "scene.json";
    r.width = 8;
    r.height = 8;
    r.spp = 1;
    r.max_depth = 1;
    return r;
  }

  FakeCoordinator fake_;
  std::unique_ptr<grpc::Server> server_;
  CallOptions call_;
  std::vector<std::string> retries_;
  fs::path dir_;
};

TEST_F(ClientRideTest, SubmitRetriesTheWholeSequenceWithOneRequestId) {
  fake_.submit_failures = 2;
  absl::StatusOr<Submitted> job = Submit(call_, Request());
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->job_id, "job-1");
  ASSERT_EQ(fake_.request_ids.size(), 3u);
  EXPECT_EQ(fake_.request_ids[0].size(), 32u);
  EXPECT_EQ(fake_.request_ids[1], fake_.request_ids[0]);
  EXPECT_EQ(fake_.request_ids[2], fake_.request_ids[0]);
  EXPECT_EQ(fake_.find_missing_calls, 3) << "uploads are checked again on each attempt";
  EXPECT_EQ(retries_.size(), 2u);
  // A second submission is a new request.
  ASSERT_TRUE(Submit(call_, Request()).ok());
  EXPECT_NE(fake_.request_ids.back(), fake_.request_ids[0]);
}

TEST_F(ClientRideTest, SubmitGivesUpWhenTheBudgetRunsOutNamingTheLastStatus) {
  fake_.submit_failures = 1000;
  call_.retry.timeout = absl::Milliseconds(200);
  absl::StatusOr<Submitted> job = Submit(call_, Request());
  ASSERT_FALSE(job.ok());
  EXPECT_EQ(job.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_TRUE(absl::StrContains(job.status().message(),
                                "coordinator fake:1 unreachable: Socket "
                                "closed (gave up after"))
      << job.status();
  const std::set<std::string> ids(fake_.request_ids.begin(), fake_.request_ids.end());
  EXPECT_EQ(ids.size(), 1u);
  EXPECT_GT(fake_.request_ids.size(), 3u);
}

TEST_F(ClientRideTest, ADrainingCoordinatorIsNotRetried) {
  fake_.draining = true;
  absl::StatusOr<Submitted> job = Submit(call_, Request());
  ASSERT_FALSE(job.ok());
  EXPECT_EQ(job.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_TRUE(absl::StrContains(job.status().message(), "draining")) << job.status();
  EXPECT_EQ(fake_.request_ids.size(), 1u);
  EXPECT_TRUE(retries_.empty());
}

TEST_F(ClientRideTest, WatchReconnectsAndProgressContinues) {
  fake_.watch_breaks = 2;
  std::vector<int64_t> seen;
  absl::StatusOr<Progress> last =
      Watch(call_, "job-1", [&](const Progress& p) { seen.push_back(p.tiles_done); });
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_EQ(last->state, "COMPLETED");
  EXPECT_EQ(seen, (std::vector<int64_t>{1, 2, 3, 10}));
  EXPECT_EQ(fake_.watch_calls, 3);
  EXPECT_EQ(retries_.size(), 2u);
}

TEST_F(ClientRideTest, WatchOfAJobGoneAfterAReconnectFailsAtOnce) {
  fake_.watch_breaks = 100;
  fake_.forget_job = true;
  absl::StatusOr<Progress> last = Watch(call_, "job-1", nullptr);
  ASSERT_FALSE(last.ok());
  EXPECT_EQ(last.status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(absl::StrContains(last.status().message(),
                                "job job-1 is gone: coordinator fake:1 came back without it"))
      << last.status();
  EXPECT_EQ(fake_.watch_calls, 2);
}

TEST_F(ClientRideTest, FetchResumesAtTheBytesWritten) {
  fake_.fetch_breaks = 2;
  const fs::path out = dir_ / "out.exr";
  absl::Status s = FetchImage(call_, "job-1", out);
  ASSERT_TRUE(s.ok()) << s;
  EXPECT_EQ(fake_.fetch_offsets, (std::vector<int64_t>{0, 1000, 2000}));
  std::ifstream in(out, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  EXPECT_EQ(bytes.str(), fake_.image);
  EXPECT_FALSE(fs::exists(out.string() + ".part"));
}

TEST_F(ClientRideTest, AFetchThatCannotResumeLeavesNoFile) {
  // A coordinator that ignores `offset` sends the start again: more bytes than size_bytes.
  fake_.fetch_breaks = 1;
  fake_.ignore_offset = true;
  fake_.fetch_chunk = 3000;
  const fs::path out = dir_ / "out.exr";
  absl::Status s = FetchImage(call_, "job-1", out);
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss) << s;
  EXPECT_TRUE(absl::StrContains(s.message(), "more than size_bytes=4500")) << s;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out.string() + ".part"));
}

TEST_F(ClientRideTest, ListJobsFollowsThePageTokens) {
  fake_.job_pages = 3;
  absl::StatusOr<std::string> text = ListJobs(call_);
  ASSERT_TRUE(text.ok()) << text.status();
  for (const char* id : {"job-p0-0", "job-p1-1", "job-p2-0", "job-p2-1"}) {
    EXPECT_TRUE(absl::StrContains(*text, id)) << id << "\n" << *text;
  }
  ASSERT_EQ(fake_.list_requests.size(), 3u);
  EXPECT_EQ(fake_.list_requests[0], std::make_pair(100, std::string()));
  EXPECT_EQ(fake_.list_requests[2], std::make_pair(100, std::string("2")));
}

}  // namespace
}  // namespace tilecast::client
