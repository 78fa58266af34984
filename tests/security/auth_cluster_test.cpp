// Authentication and authorization against real processes on 127.0.0.1 over TLS: every RPC
// without a credential, credentials of the other API, users' jobs and blobs kept apart, and the
// refusals to start without TLS or authentication.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>

#include "client/client.h"
#include "tests/integration/harness.h"
#include "tests/security/secure_farm.h"
#include "tilecast/v1/worker_service.grpc.pb.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

#define EXPECT_CODE(expr, code, text)                                                          \
  do {                                                                                         \
    const grpc::Status s_ = (expr);                                                            \
    EXPECT_EQ(s_.error_code(), grpc::StatusCode::code) << #expr << ": " << s_.error_message(); \
    EXPECT_NE(s_.error_message().find(text), std::string::npos)                                \
        << #expr << ": " << s_.error_message();                                                \
  } while (0)

struct Context {
  grpc::ClientContext context;
  Context() { context.set_deadline(Soon()); }
};

// Each RenderService RPC once; returns its status.
struct ClientCalls {
  v1::RenderService::Stub& stub;
  grpc::Status FindMissingBlobs() {
    Context c;
    v1::FindMissingBlobsRequest r;
    v1::FindMissingBlobsResponse out;
    r.add_digests(rpc::Sha256Hex("x"));
    return stub.FindMissingBlobs(&c.context, r, &out);
  }
  grpc::Status UploadBlob() {
    Context c;
    v1::UploadBlobResponse out;
    auto writer = stub.UploadBlob(&c.context, &out);
    v1::UploadBlobRequest chunk;
    chunk.set_digest(rpc::Sha256Hex("x"));
    chunk.set_size_bytes(1);
    chunk.set_data("x");
    writer->Write(chunk);
    writer->WritesDone();
    return writer->Finish();
  }
  grpc::Status SubmitJob() {
    Context c;
    v1::SubmitJobRequest r;
    v1::SubmitJobResponse out;
    return stub.SubmitJob(&c.context, r, &out);
  }
  grpc::Status WatchJob(const std::string& job_id) {
    Context c;
    v1::WatchJobRequest r;
    r.set_job_id(job_id);
    auto reader = stub.WatchJob(&c.context, r);
    v1::WatchJobResponse out;
    while (reader->Read(&out)) {  // The stream ends after the job's terminal state.
    }
    return reader->Finish();
  }
  grpc::Status GetJob(const std::string& job_id, v1::JobStatus* status = nullptr) {
    Context c;
    v1::GetJobRequest r;
    r.set_job_id(job_id);
    v1::GetJobResponse out;
    grpc::Status s = stub.GetJob(&c.context, r, &out);
    if (status != nullptr) *status = out.status();
    return s;
  }
  grpc::Status ListJobs(v1::ListJobsResponse* out) {
    Context c;
    return stub.ListJobs(&c.context, v1::ListJobsRequest(), out);
  }
  grpc::Status CancelJob(const std::string& job_id) {
    Context c;
    v1::CancelJobRequest r;
    r.set_job_id(job_id);
    v1::CancelJobResponse out;
    return stub.CancelJob(&c.context, r, &out);
  }
  grpc::Status SetJobPriority(const std::string& job_id, int priority,
                              v1::JobStatus* status = nullptr) {
    Context c;
    v1::SetJobPriorityRequest r;
    r.set_job_id(job_id);
    r.set_priority(priority);
    v1::SetJobPriorityResponse out;
    grpc::Status s = stub.SetJobPriority(&c.context, r, &out);
    if (status != nullptr) *status = out.status();
    return s;
  }
  grpc::Status FetchImage(const std::string& job_id, std::string* bytes = nullptr) {
    Context c;
    v1::FetchImageRequest r;
    r.set_job_id(job_id);
    auto reader = stub.FetchImage(&c.context, r);
    v1::FetchImageResponse out;
    while (reader->Read(&out)) {
      if (bytes != nullptr) *bytes += out.data();
    }
    return reader->Finish();
  }
  grpc::Status ListWorkers() {
    Context c;
    v1::ListWorkersResponse out;
    return stub.ListWorkers(&c.context, v1::ListWorkersRequest(), &out);
  }
};

grpc::Status Attach(v1::WorkerService::Stub& stub) {
  Context c;
  auto stream = stub.Attach(&c.context);
  v1::AttachRequest hello;
  hello.mutable_register_()->set_name("intruder");
  hello.mutable_register_()->set_threads(1);
  stream->Write(hello);
  v1::AttachResponse out;
  while (stream->Read(&out)) c.context.TryCancel();  // Registered: not what these tests want.
  return stream->Finish();
}

grpc::Status FetchBlob(v1::WorkerService::Stub& stub, const std::string& digest) {
  Context c;
  v1::FetchBlobRequest r;
  r.set_digest(digest);
  auto reader = stub.FetchBlob(&c.context, r);
  v1::FetchBlobResponse out;
  while (reader->Read(&out)) {
  }
  return reader->Finish();
}

client::CallOptions CallAs(const Cluster& cluster, const SecureFarm& farm,
                           const std::string& user) {
  client::CallOptions call;
  call.coordinator = cluster.address();
  call.security = farm.Client(user);
  call.rpc_timeout = absl::Seconds(20);
  call.wait_timeout = absl::Seconds(90);
  return call;
}

client::JobRequest SmallJob(const fs::path& scene) {
  client::JobRequest r;
  r.scene = scene;
  r.width = 40;
  r.height = 30;
  r.spp = 1;
  r.tile_size = 16;
  return r;
}

TEST(AuthCluster, EveryRpcWithoutACredentialIsUnauthenticated) {
  SecureFarm farm("auth-none");
  Cluster cluster({}, farm.Security());
  auto anonymous = StubFor<v1::RenderService>(cluster.address(), farm.Client(""));
  ClientCalls calls{*anonymous};
  const std::string job = "job-00000000000000000000000000000000";
  v1::ListJobsResponse jobs;
  EXPECT_CODE(calls.FindMissingBlobs(), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.UploadBlob(), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.SubmitJob(), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.WatchJob(job), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.GetJob(job), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.ListJobs(&jobs), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.CancelJob(job), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.SetJobPriority(job, 1), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.FetchImage(job), UNAUTHENTICATED, "RenderService: no valid credential");
  EXPECT_CODE(calls.ListWorkers(), UNAUTHENTICATED, "--token-file or TILECAST_TOKEN");
  auto anonymous_worker = StubFor<v1::WorkerService>(cluster.address(), farm.Client(""));
  EXPECT_CODE(Attach(*anonymous_worker), UNAUTHENTICATED, "WorkerService: no valid credential");
  EXPECT_CODE(FetchBlob(*anonymous_worker, rpc::Sha256Hex("x")), UNAUTHENTICATED,
              "--join-token-file or TILECAST_JOIN_TOKEN");

  // A token nobody holds is no better than none.
  rpc::ClientSecurity wrong = farm.Client("");
  wrong.token = "guessed";
  auto guesser = StubFor<v1::RenderService>(cluster.address(), wrong);
  EXPECT_CODE(ClientCalls{*guesser}.ListJobs(&jobs), UNAUTHENTICATED, "no valid credential");

  // Credentials of the other API.
  auto user_as_worker = StubFor<v1::WorkerService>(cluster.address(), farm.Client("root"));
  EXPECT_CODE(Attach(*user_as_worker), PERMISSION_DENIED, "user \"root\" is not a worker");
  EXPECT_CODE(FetchBlob(*user_as_worker, rpc::Sha256Hex("x")), PERMISSION_DENIED,
              "user \"root\" is not a worker");
  auto worker_as_user = StubFor<v1::RenderService>(cluster.address(), farm.Client("worker"));
  EXPECT_CODE(ClientCalls{*worker_as_user}.ListJobs(&jobs), PERMISSION_DENIED,
              "a worker credential cannot call the client API");
  EXPECT_CODE(ClientCalls{*worker_as_user}.SubmitJob(), PERMISSION_DENIED,
              "a worker credential cannot call the client API");
  ASSERT_TRUE(cluster.ListWorkers().ok());
  EXPECT_EQ(cluster.ListWorkers()->workers_size(), 0) << "an intruder registered";
}

TEST(AuthCluster, UsersSeeOnlyTheirOwnJobsAndBlobsAdminSeesAll) {
  SecureFarm farm("auth-owner");
  Cluster cluster({}, farm.Security());
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const client::CallOptions alice = CallAs(cluster, farm, "alice");
  auto bob_stub = StubFor<v1::RenderService>(cluster.address(), farm.Client("bob"));
  auto alice_stub = StubFor<v1::RenderService>(cluster.address(), farm.Client("alice"));
  ClientCalls bob{*bob_stub}, root{cluster.stub()}, alice_calls{*alice_stub};

  // No worker yet: the job stays QUEUED and can be cancelled.
  absl::StatusOr<client::Submitted> queued = client::Submit(alice, SmallJob(scene));
  ASSERT_TRUE(queued.ok()) << queued.status() << cluster.Logs();
  EXPECT_TRUE(std::regex_match(queued->job_id, std::regex("job-[0-9a-f]{32}"))) << queued->job_id;
  const std::string not_found = "job_id: no job \"" + queued->job_id + "\"";
  EXPECT_CODE(bob.GetJob(queued->job_id), NOT_FOUND, not_found);
  EXPECT_CODE(bob.CancelJob(queued->job_id), NOT_FOUND, not_found);
  EXPECT_CODE(bob.WatchJob(queued->job_id), NOT_FOUND, not_found);
  v1::ListJobsResponse listed;
  ASSERT_TRUE(bob.ListJobs(&listed).ok());
  EXPECT_EQ(listed.jobs_size(), 0);
  listed.Clear();
  ASSERT_TRUE(root.ListJobs(&listed).ok());
  ASSERT_EQ(listed.jobs_size(), 1);
  EXPECT_EQ(listed.jobs(0).job_id(), queued->job_id);
  EXPECT_TRUE(root.CancelJob(queued->job_id).ok()) << "the admin may cancel anyone's job";

  // Alice's files exist for alice, not for bob; a worker not holding one of her jobs cannot
  // fetch them.
  const std::string scene_digest = *rpc::Sha256File(scene);
  {
    Context c;
    v1::FindMissingBlobsRequest r;
    r.add_digests(scene_digest);
    v1::FindMissingBlobsResponse as_bob, as_alice;
    ASSERT_TRUE(bob_stub->FindMissingBlobs(&c.context, r, &as_bob).ok());
    EXPECT_EQ(as_bob.missing_digests_size(), 1) << "bob learns that alice uploaded the file";
    Context c2;
    ASSERT_TRUE(alice_stub->FindMissingBlobs(&c2.context, r, &as_alice).ok());
    EXPECT_EQ(as_alice.missing_digests_size(), 0);
    // Nor can bob name alice's file in a job without uploading it himself.
    Context c3;
    v1::SubmitJobRequest job;
    v1::BundleFile* file = job.mutable_bundle()->add_files();
    file->set_path("scene.json");
    file->set_digest(scene_digest);
    file->set_size_bytes(int64_t(std::filesystem::file_size(scene)));
    job.mutable_bundle()->set_scene_path("scene.json");
    job.mutable_settings()->set_width(8);
    job.mutable_settings()->set_height(8);
    job.mutable_settings()->set_spp(1);
    job.mutable_settings()->set_max_depth(1);
    job.set_format(v1::IMAGE_FORMAT_EXR);
    v1::SubmitJobResponse submitted;
    EXPECT_CODE(bob_stub->SubmitJob(&c3.context, job, &submitted), FAILED_PRECONDITION,
                "bundle.files[0] (\"scene.json\"): digest " + scene_digest.substr(0, 12) +
                    "... was not uploaded; call UploadBlob first");
  }
  absl::StatusOr<client::Submitted> bobs =
      client::Submit(CallAs(cluster, farm, "bob"), SmallJob(scene));
  ASSERT_TRUE(bobs.ok()) << bobs.status();
  EXPECT_GT(bobs->upload.files_uploaded, 0) << "bob's upload must not reuse alice's silently";
  auto worker_stub = StubFor<v1::WorkerService>(cluster.address(), farm.Client("worker"));
  EXPECT_CODE(FetchBlob(*worker_stub, scene_digest), NOT_FOUND,
              "digest: no stored file " + scene_digest);

  // With a worker, alice's job completes; only alice and the admin can watch and fetch it.
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  absl::StatusOr<client::Submitted> done = client::Submit(alice, SmallJob(scene));
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_NE(done->job_id, queued->job_id);
  absl::StatusOr<v1::JobStatus> final_status = cluster.WaitForJob(done->job_id);
  ASSERT_TRUE(final_status.ok()) << final_status.status() << cluster.Logs();
  ASSERT_EQ(final_status->state(), v1::JOB_STATE_COMPLETED) << cluster.Logs();
  const std::string not_found_done = "job_id: no job \"" + done->job_id + "\"";
  EXPECT_CODE(bob.FetchImage(done->job_id), NOT_FOUND, not_found_done);
  EXPECT_CODE(bob.GetJob(done->job_id), NOT_FOUND, not_found_done);
  EXPECT_CODE(bob.WatchJob(done->job_id), NOT_FOUND, not_found_done);
  std::string alice_image, root_image;
  EXPECT_TRUE(alice_calls.FetchImage(done->job_id, &alice_image).ok());
  EXPECT_TRUE(root.FetchImage(done->job_id, &root_image).ok());
  EXPECT_FALSE(alice_image.empty());
  EXPECT_EQ(alice_image, root_image);
  EXPECT_TRUE(alice_calls.WatchJob(done->job_id).ok());
  // Bob's own job rendered too, from bob's own upload.
  absl::StatusOr<v1::JobStatus> bob_done = cluster.WaitForJob(bobs->job_id);
  ASSERT_TRUE(bob_done.ok());
  EXPECT_EQ(bob_done->state(), v1::JOB_STATE_COMPLETED);
}

// A viewer (a farm's monitor screen, the dashboard's read-only user) sees every job and worker
// and changes nothing; a user still changes only its own jobs.
TEST(AuthCluster, AViewerSeesEveryJobAndChangesNone) {
  SecureFarm farm("auth-viewer");
  Cluster cluster({}, farm.Security());
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  auto carol_stub = StubFor<v1::RenderService>(cluster.address(), farm.Client("carol"));
  auto bob_stub = StubFor<v1::RenderService>(cluster.address(), farm.Client("bob"));
  auto alice_stub = StubFor<v1::RenderService>(cluster.address(), farm.Client("alice"));
  ClientCalls carol{*carol_stub}, bob{*bob_stub}, alice{*alice_stub};

  // No worker: the job stays QUEUED.
  absl::StatusOr<client::Submitted> queued =
      client::Submit(CallAs(cluster, farm, "alice"), SmallJob(scene));
  ASSERT_TRUE(queued.ok()) << queued.status() << cluster.Logs();
  const std::string& job = queued->job_id;
  v1::JobStatus seen;
  ASSERT_TRUE(carol.GetJob(job, &seen).ok());
  EXPECT_EQ(seen.owner(), "alice");
  v1::ListJobsResponse listed;
  ASSERT_TRUE(carol.ListJobs(&listed).ok());
  ASSERT_EQ(listed.jobs_size(), 1);
  EXPECT_EQ(listed.jobs(0).job_id(), job);
  EXPECT_TRUE(carol.ListWorkers().ok());

  const std::string viewer = "user \"carol\" is a viewer and may not ";
  EXPECT_CODE(carol.CancelJob(job), PERMISSION_DENIED, "job_id: " + viewer + "cancel " + job);
  EXPECT_CODE(carol.SetJobPriority(job, 5), PERMISSION_DENIED,
              "job_id: " + viewer + "change the priority of " + job);
  EXPECT_CODE(carol.SubmitJob(), PERMISSION_DENIED,
              "SubmitJob: " + viewer + "upload files or submit jobs");
  EXPECT_CODE(carol.UploadBlob(), PERMISSION_DENIED, "UploadBlob: " + viewer);
  EXPECT_CODE(carol.FindMissingBlobs(), PERMISSION_DENIED, "FindMissingBlobs: " + viewer);
  absl::StatusOr<client::Submitted> refused =
      client::Submit(CallAs(cluster, farm, "carol"), SmallJob(scene));
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kPermissionDenied) << refused.status();

  // Another user's job does not exist for bob, whatever he asks; alice changes her own.
  EXPECT_CODE(bob.SetJobPriority(job, 5), NOT_FOUND, "job_id: no job \"" + job + "\"");
  v1::JobStatus changed;
  ASSERT_TRUE(alice.SetJobPriority(job, 7, &changed).ok());
  EXPECT_EQ(changed.priority(), 7);
  ASSERT_TRUE(carol.GetJob(job, &seen).ok());
  EXPECT_EQ(seen.priority(), 7);
  EXPECT_EQ(seen.state(), v1::JOB_STATE_QUEUED) << "nothing carol asked changed the job";
  EXPECT_TRUE(alice.CancelJob(job).ok());
}

TEST(AuthCluster, CliWithoutATokenExitsNamingTheTokenFlags) {
  SecureFarm farm("auth-cli");
  ClusterSecurity security = farm.Security();
  security.cli_flags = {"--tls-ca", farm.ca.string()};  // No --token-file, no TILECAST_TOKEN.
  Cluster cluster({}, security);
  std::string printed;
  EXPECT_NE(cluster.RunCli({"jobs"}, &printed), 0) << printed;
  EXPECT_NE(printed.find("--token-file or TILECAST_TOKEN"), std::string::npos) << printed;
  EXPECT_EQ(cluster.RunCli({"jobs", "--token-file", farm.token_file("alice").string()}, &printed),
            0)
      << printed;
}

// Runs `binary args` to its end (bounded) and returns the exit code and what it printed.
int RunToEnd(const std::string& binary, const std::vector<std::string>& args, const fs::path& log,
             std::string* printed) {
  Process process(binary, args, log);
  const int code = process.Wait(absl::Seconds(20)).value_or(-1);
  *printed = process.log_text();
  return code;
}

TEST(AuthCluster, ProgramsRefuseToRunWithoutTlsOrAuthenticationUnlessTold) {
  const fs::path dir = MakeTempDir("auth-refuse");
  std::string printed;
  EXPECT_EQ(
      RunToEnd(TILECAST_COORDINATOR_BIN, {"--listen", "127.0.0.1:0"}, dir / "a.log", &printed), 1);
  EXPECT_NE(printed.find("--tls-cert FILE and --tls-key FILE"), std::string::npos) << printed;
  EXPECT_NE(printed.find("--insecure-plaintext"), std::string::npos) << printed;
  EXPECT_EQ(RunToEnd(TILECAST_COORDINATOR_BIN, {"--listen", "127.0.0.1:0", "--insecure-plaintext"},
                     dir / "b.log", &printed),
            1);
  EXPECT_NE(printed.find("--users-file FILE"), std::string::npos) << printed;
  EXPECT_NE(printed.find("--no-auth"), std::string::npos) << printed;
  EXPECT_NE(
      RunToEnd(TILECAST_WORKER_BIN, {"--coordinator", "127.0.0.1:1"}, dir / "c.log", &printed), 0);
  EXPECT_NE(printed.find("--tls-ca FILE"), std::string::npos) << printed;
  EXPECT_NE(
      RunToEnd(ClientBinary(), {"jobs", "--coordinator", "127.0.0.1:1"}, dir / "d.log", &printed),
      0);
  EXPECT_NE(printed.find("--tls-ca FILE"), std::string::npos) << printed;
  EXPECT_NE(RunToEnd(ClientBinary(),
                     {"render", (SourceDir() / "scenes/cornell_box.json").string(), "--listen",
                      "127.0.0.1:0", "-o", (dir / "x.png").string()},
                     dir / "e.log", &printed),
            0);
  EXPECT_NE(printed.find("add --insecure-plaintext --no-auth"), std::string::npos) << printed;

  // Told explicitly, the coordinator starts and says so loudly.
  Cluster cluster;
  ASSERT_TRUE(cluster.ListWorkers().ok()) << cluster.Logs();
  const std::string log = cluster.coordinator().log_text();
  EXPECT_NE(log.find("level=warn"), std::string::npos) << log;
  EXPECT_NE(log.find("flag=--no-auth"), std::string::npos) << log;
  EXPECT_NE(log.find("flag=--insecure-plaintext"), std::string::npos) << log;
  std::error_code error;
  if (!::testing::Test::HasFailure()) fs::remove_all(dir, error);
}

}  // namespace
}  // namespace tilecast::testing
