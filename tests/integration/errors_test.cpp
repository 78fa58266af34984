// Every error status of the client-facing API, triggered against a real coordinator, with a
// message that names the field. Also health checking and draining.
#include <gtest/gtest.h>
#include <signal.h>

#include <fstream>
#include <future>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/generic/generic_stub.h"
#include "tests/integration/harness.h"
#include "tilecast/v1/worker_service.grpc.pb.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

std::string Digest(const std::string& text) { return rpc::Sha256Hex(text); }

struct Call {
  grpc::ClientContext context;
  Call() { context.set_deadline(rpc::DeadlineAfter(absl::Seconds(10))); }
};

v1::SubmitJobRequest ValidJob(const std::string& scene_text) {
  v1::SubmitJobRequest r;
  r.mutable_bundle()->set_scene_path("scene.json");
  auto* f = r.mutable_bundle()->add_files();
  f->set_path("scene.json");
  f->set_digest(Digest(scene_text));
  f->set_size_bytes(int64_t(scene_text.size()));
  r.mutable_settings()->set_width(64);
  r.mutable_settings()->set_height(48);
  r.mutable_settings()->set_spp(1);
  r.mutable_settings()->set_max_depth(1);
  r.set_tile_size(16);
  r.set_format(v1::IMAGE_FORMAT_EXR);
  return r;
}

// The whole message is compared: it must name the field first, then say what is wrong with it.
#define EXPECT_STATUS(expr, code, message)                                    \
  do {                                                                        \
    const grpc::Status s_ = (expr);                                           \
    EXPECT_EQ(s_.error_code(), grpc::StatusCode::code) << s_.error_message(); \
    EXPECT_EQ(s_.error_message(), (message));                                 \
  } while (0)

// Uploads `data` under the digest of `claimed` (a client bug or corruption on the way).
grpc::Status UploadClaiming(v1::RenderService::Stub& stub, const std::string& data,
                            const std::string& claimed) {
  Call call;
  v1::UploadBlobResponse response;
  auto writer = stub.UploadBlob(&call.context, &response);
  v1::UploadBlobRequest chunk;
  chunk.set_digest(Digest(claimed));
  chunk.set_size_bytes(int64_t(data.size()));
  chunk.set_data(data);
  writer->Write(chunk);
  writer->WritesDone();
  return writer->Finish();
}

void AddFile(v1::SubmitJobRequest* r, const std::string& path, const std::string& text) {
  auto* f = r->mutable_bundle()->add_files();
  f->set_path(path);
  f->set_digest(Digest(text));
  f->set_size_bytes(int64_t(text.size()));
}

// A filter that is sent must name its type, carry only its own parameters, and be in range;
// each refusal names the field under settings.filter.
TEST(Errors, BadPixelFilterNamesItsField) {
  Cluster cluster;
  auto& stub = cluster.stub();
  const std::string scene = "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]}}";
  ASSERT_TRUE(Upload(stub, scene).ok());
  auto bad = ValidJob(scene);
  bad.mutable_settings()->mutable_filter();  // Present, type UNSPECIFIED.
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "settings.filter.type: required when settings.filter is set (BOX, TENT, "
                "GAUSSIAN, MITCHELL or LANCZOS)");
  bad = ValidJob(scene);
  bad.mutable_settings()->mutable_filter()->set_type(static_cast<v1::PixelFilterType>(9));
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "settings.filter.type: 9 is not a PixelFilterType (1: BOX ... 5: LANCZOS)");
  bad = ValidJob(scene);
  bad.mutable_settings()->mutable_filter()->set_type(v1::PIXEL_FILTER_TYPE_MITCHELL);
  bad.mutable_settings()->mutable_filter()->set_sigma(1.0);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "settings.filter.sigma: only for type GAUSSIAN, not PIXEL_FILTER_TYPE_MITCHELL");
  bad = ValidJob(scene);
  bad.mutable_settings()->mutable_filter()->set_type(v1::PIXEL_FILTER_TYPE_TENT);
  bad.mutable_settings()->mutable_filter()->set_radius(-1);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "settings.filter.radius: must be 0 (the type's default) or in (0, 8] pixels, got "
                "-1");
  bad = ValidJob(scene);
  bad.mutable_settings()->mutable_filter()->set_type(v1::PIXEL_FILTER_TYPE_MITCHELL);
  bad.mutable_settings()->mutable_filter()->set_b(1.5);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "settings.filter.b: must be in [0, 1], got 1.5");
  bad = ValidJob(scene);
  bad.mutable_settings()->mutable_filter()->set_type(v1::PIXEL_FILTER_TYPE_GAUSSIAN);
  bad.mutable_settings()->mutable_filter()->set_sigma(0);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "settings.filter.sigma: must be in (0, 8] pixels, got 0");
  // B = 0 is a real Mitchell filter (explicit presence), accepted and echoed.
  auto good = ValidJob(scene);
  good.mutable_settings()->mutable_filter()->set_type(v1::PIXEL_FILTER_TYPE_MITCHELL);
  good.mutable_settings()->mutable_filter()->set_b(0);
  good.mutable_settings()->mutable_filter()->set_c(0.5);
  std::string id;
  ASSERT_TRUE(Submit(stub, good, &id).ok());
  auto job = cluster.GetJob(id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->settings().filter().type(), v1::PIXEL_FILTER_TYPE_MITCHELL);
  EXPECT_TRUE(job->settings().filter().has_b());
  EXPECT_EQ(job->settings().filter().b(), 0.0);
  EXPECT_EQ(job->settings().filter().c(), 0.5);
  EXPECT_FALSE(job->settings().filter().has_sigma());
}

TEST(Errors, EveryStatusCodeNamesTheField) {
  Cluster cluster(
      {"--max-queued-jobs", "1", "--max-image-pixels", "100000", "--max-bundle-mb", "1"});
  auto& stub = cluster.stub();
  const std::string scene = "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]}}";
  ASSERT_TRUE(Upload(stub, scene).ok());

  // INVALID_ARGUMENT.
  auto bad = ValidJob(scene);
  bad.mutable_settings()->set_width(0);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT, "settings.width: must be >= 1");
  bad = ValidJob(scene);
  bad.set_format(v1::IMAGE_FORMAT_UNSPECIFIED);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT, "format: required (EXR, PNG, TIFF or JPEG)");
  bad = ValidJob(scene);
  bad.mutable_bundle()->mutable_files(0)->set_path("../escape.json");
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "bundle.files[0].path: \"../escape.json\" must be a relative path inside the "
                "bundle (no '..' parts)");
  bad = ValidJob(scene);
  bad.set_tile_size(-3);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT, "tile_size: must be >= 0");
  bad = ValidJob(scene);
  bad.set_priority(1000);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT, "priority: must be in [-100, 100]");
  EXPECT_STATUS(Upload(stub, "abc", 5), INVALID_ARGUMENT,
                "size_bytes: declared 5 bytes, received 3");
  bad = ValidJob(scene);
  bad.set_quality("ultra");
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "quality: unknown preset \"ultra\"; valid presets are draft, preview, final");
  bad = ValidJob(scene);
  bad.set_tile_precision(static_cast<v1::TilePrecision>(7));  // Proto3 enums are open.
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                "tile_precision: 7 is not a TilePrecision (0 or 1: FLOAT32, 2: FLOAT16)");

  // RESOURCE_EXHAUSTED: image size, upload size, queued jobs (a declared size that is not the
  // stored one is INVALID_ARGUMENT; the bundle total from real bytes: tests/security).
  bad = ValidJob(scene);
  bad.mutable_settings()->set_width(1000);
  bad.mutable_settings()->set_height(1000);
  EXPECT_STATUS(Submit(stub, bad), RESOURCE_EXHAUSTED,
                "settings.width x settings.height: 1000x1000 = 1000000 pixels exceeds the "
                "coordinator's limit of 100000 (--max-image-pixels)");
  EXPECT_STATUS(Upload(stub, "big", 2 << 20), RESOURCE_EXHAUSTED,
                "size_bytes: 2097152 bytes exceeds the coordinator's limit of 1048576 bytes per "
                "scene (--max-bundle-mb)");
  bad = ValidJob(scene);
  bad.mutable_bundle()->mutable_files(0)->set_size_bytes(3 << 20);
  EXPECT_STATUS(Submit(stub, bad), INVALID_ARGUMENT,
                absl::StrCat("bundle.files[0].size_bytes: declared 3145728 bytes, the stored file "
                             "has ",
                             scene.size()));

  // FAILED_PRECONDITION: a file that was never uploaded.
  bad = ValidJob(scene);
  AddFile(&bad, "meshes/never.obj", "never uploaded");
  EXPECT_STATUS(Submit(stub, bad), FAILED_PRECONDITION,
                absl::StrCat("bundle.files[1] (\"meshes/never.obj\"): digest ",
                             Digest("never uploaded").substr(0, 12),
                             "... was not uploaded; call UploadBlob first"));

  // One job may be queued (no workers): the second is over the limit.
  std::string job_id;
  ASSERT_TRUE(Submit(stub, ValidJob(scene), &job_id).ok());
  EXPECT_STATUS(Submit(stub, ValidJob(scene)), RESOURCE_EXHAUSTED,
                "jobs: 1 queued or running jobs is the coordinator's limit (--max-queued-jobs); "
                "retry later");
  auto queued = cluster.GetJob(job_id);
  ASSERT_TRUE(queued.ok());
  EXPECT_EQ(queued->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(queued->queue_position(), 0);

  // FAILED_PRECONDITION: the image of a job that has not completed; cancelling twice.
  {
    Call call;
    v1::FetchImageRequest r;
    r.set_job_id(job_id);
    auto reader = stub.FetchImage(&call.context, r);
    v1::FetchImageResponse chunk;
    while (reader->Read(&chunk)) {
    }
    EXPECT_STATUS(
        reader->Finish(), FAILED_PRECONDITION,
        absl::StrCat("job_id: ", job_id, " is QUEUED; the image exists once it is COMPLETED"));
  }
  {
    Call call;
    v1::CancelJobRequest r;
    r.set_job_id(job_id);
    v1::CancelJobResponse response;
    ASSERT_TRUE(stub.CancelJob(&call.context, r, &response).ok());
    Call again;
    EXPECT_STATUS(
        stub.CancelJob(&again.context, r, &response), FAILED_PRECONDITION,
        absl::StrCat("job_id: ", job_id, " job is CANCELLED (finished); cannot become CANCELLED"));
  }

  // NOT_FOUND: unknown job (get, watch, cancel) and unknown file on the worker side.
  {
    Call call;
    v1::GetJobRequest r;
    r.set_job_id("job-999999");
    v1::GetJobResponse response;
    EXPECT_STATUS(stub.GetJob(&call.context, r, &response), NOT_FOUND,
                  "job_id: no job \"job-999999\"");
  }
  {
    Call call;
    v1::WatchJobRequest r;
    r.set_job_id("job-999999");
    auto reader = stub.WatchJob(&call.context, r);
    v1::WatchJobResponse m;
    while (reader->Read(&m)) {
    }
    EXPECT_STATUS(reader->Finish(), NOT_FOUND, "job_id: no job \"job-999999\"");
  }
  {
    Call call;
    v1::CancelJobRequest r;
    r.set_job_id("job-999999");
    v1::CancelJobResponse response;
    EXPECT_STATUS(stub.CancelJob(&call.context, r, &response), NOT_FOUND,
                  "job_id: no job \"job-999999\"");
  }
  {
    auto worker_stub = v1::WorkerService::NewStub(
        *rpc::MakeChannel(cluster.address(), rpc::ClientSecurity::Plaintext()));
    Call call;
    v1::FetchBlobRequest r;
    r.set_digest(Digest("nothing"));
    auto reader = worker_stub->FetchBlob(&call.context, r);
    v1::FetchBlobResponse m;
    while (reader->Read(&m)) {
    }
    EXPECT_STATUS(reader->Finish(), NOT_FOUND,
                  absl::StrCat("digest: no stored file ", Digest("nothing")));
  }
}

// Data that does not hash to its claimed digest is rejected and not stored: a job naming that
// digest is refused as if nothing had been uploaded, and nothing is served to workers.
TEST(Errors, UploadWhoseDataDoesNotMatchItsDigestIsRejectedAndNotStored) {
  Cluster cluster;
  auto& stub = cluster.stub();
  const std::string scene = "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]}}";
  const std::string corrupted = "{\"camera\": {\"eye\": [0, 0, 6], \"look_at\": [0, 0, 0]}}";
  ASSERT_EQ(corrupted.size(), scene.size());  // Only the hash can tell them apart.
  EXPECT_STATUS(
      UploadClaiming(stub, corrupted, scene), INVALID_ARGUMENT,
      absl::StrCat("digest: the data hashes to ", Digest(corrupted), ", not ", Digest(scene)));
  EXPECT_EQ(cluster.Stats().files_stored(), 0);
  EXPECT_EQ(cluster.Stats().files_uploaded(), 0);
  EXPECT_STATUS(
      Submit(stub, ValidJob(scene)), FAILED_PRECONDITION,
      absl::StrCat("bundle.files[0] (\"scene.json\"): digest ", Digest(scene).substr(0, 12),
                   "... was not uploaded; call UploadBlob first"));
  {
    auto worker_stub = v1::WorkerService::NewStub(
        *rpc::MakeChannel(cluster.address(), rpc::ClientSecurity::Plaintext()));
    for (const std::string& digest : {Digest(scene), Digest(corrupted)}) {
      Call call;
      v1::FetchBlobRequest r;
      r.set_digest(digest);
      auto reader = worker_stub->FetchBlob(&call.context, r);
      v1::FetchBlobResponse m;
      while (reader->Read(&m)) {
      }
      EXPECT_STATUS(reader->Finish(), NOT_FOUND, absl::StrCat("digest: no stored file ", digest));
    }
  }
  // The honest upload of the same digest then works.
  ASSERT_TRUE(Upload(stub, scene).ok());
  EXPECT_EQ(cluster.Stats().files_stored(), 1);
  EXPECT_TRUE(Submit(stub, ValidJob(scene)).ok());
}

// Tiles must fit one message, and a job may not have more tiles than the coordinator tracks.
TEST(Errors, TileSizeLimits) {
  Cluster cluster;  // Default limits: 2^22 pixels per tile, 2^22 tiles per job.
  auto& stub = cluster.stub();
  const std::string scene = "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]}}";
  ASSERT_TRUE(Upload(stub, scene).ok());
  auto job = ValidJob(scene);
  job.mutable_settings()->set_width(2049);
  job.mutable_settings()->set_height(2048);
  job.set_tile_size(4096);  // One tile of the whole image: 2049 * 2048 = 2^22 + 2048 pixels.
  EXPECT_STATUS(Submit(stub, job), RESOURCE_EXHAUSTED,
                "tile_size: tiles of 4196352 pixels exceed the limit of 4194304 pixels per tile "
                "message");
  job.set_tile_size(2048);  // Exactly 2^22 pixels per tile: accepted.
  std::string job_id;
  EXPECT_TRUE(Submit(stub, job, &job_id).ok());
  job.set_tile_size(1);  // 2^22 + 2048 one-pixel tiles.
  EXPECT_STATUS(Submit(stub, job), RESOURCE_EXHAUSTED,
                "tile_size: 4196352 tiles exceed the limit of 4194304 per job");
}

// A scene whose only object is the mesh file at `mesh_path`, lit by one point light.
std::string OneMeshScene(const std::string& mesh_path) {
  return absl::StrCat(
      "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]},"
      " \"lights\": [{\"type\": \"point\", \"position\": [0, 3, 3], \"intensity\": 10}],"
      " \"objects\": [{\"type\": \"mesh\", \"file\": \"",
      mesh_path, "\"}]}");
}

// Submits `request` (its files uploaded already), starts one worker and waits for the end.
v1::JobStatus RunOnOneWorker(Cluster& cluster, const v1::SubmitJobRequest& request) {
  std::string job_id;
  EXPECT_TRUE(Submit(cluster.stub(), request, &job_id).ok());
  cluster.AddWorker(1);
  auto done = cluster.WaitForJob(job_id, absl::Seconds(30));
  EXPECT_TRUE(done.ok()) << done.status() << cluster.Logs();
  return done.ok() ? *done : v1::JobStatus();
}

// A scene the coordinator accepts (it only stores files) but a worker cannot load: the job
// fails, with the worker's message naming the file and the cause.
TEST(Errors, JobThatAWorkerCannotLoadFailsNamingTheCause) {
  Cluster cluster;
  auto& stub = cluster.stub();
  const std::string scene = OneMeshScene("meshes/broken.obj");
  const std::string broken_mesh = "this is not an OBJ file\n";
  ASSERT_TRUE(Upload(stub, scene).ok());
  ASSERT_TRUE(Upload(stub, broken_mesh).ok());
  auto request = ValidJob(scene);
  AddFile(&request, "meshes/broken.obj", broken_mesh);
  const v1::JobStatus done = RunOnOneWorker(cluster, request);
  EXPECT_EQ(done.state(), v1::JOB_STATE_FAILED) << cluster.Logs();
  // The prefix is ours (worker, field, file); the rest is assimp's own reason.
  const std::string prefix = "worker w-1: mesh \"meshes/broken.obj\": cannot be read: ";
  EXPECT_TRUE(absl::StartsWith(done.error(), prefix)) << done.error();
  EXPECT_GT(done.error().size(), prefix.size()) << "no cause after the file name";
  EXPECT_EQ(done.tiles_done(), 0);
}

// A file that changed in the coordinator's store after it was uploaded (disk corruption, an
// operator's mistake) must not be rendered: the worker checks every fetched file against the
// digest the job names, and the job fails saying which file.
TEST(Errors, AFileCorruptedInTheCoordinatorsStoreFailsTheJob) {
  Cluster cluster;
  auto& stub = cluster.stub();
  const std::string scene = OneMeshScene("meshes/tri.obj");
  const std::string mesh = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n";
  ASSERT_TRUE(Upload(stub, scene).ok());
  ASSERT_TRUE(Upload(stub, mesh).ok());
  // Still a valid OBJ, so only the digest check can tell.
  const fs::path stored = cluster.dir() / "data" / "blobs" / Digest(mesh);
  ASSERT_TRUE(fs::exists(stored));
  std::ofstream(stored, std::ios::binary | std::ios::trunc)
      << "v -2 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n";
  auto request = ValidJob(scene);
  AddFile(&request, "meshes/tri.obj", mesh);
  const v1::JobStatus done = RunOnOneWorker(cluster, request);
  EXPECT_EQ(done.state(), v1::JOB_STATE_FAILED) << cluster.Logs();
  EXPECT_EQ(done.error(), "worker w-1: fetching \"meshes/tri.obj\": digest mismatch");
  EXPECT_EQ(done.tiles_done(), 0);
}

TEST(Quality, PresetFillsWhatTheRequestLeavesUnset) {
  Cluster cluster;  // No workers: jobs stay queued, their resolved settings are visible.
  auto& stub = cluster.stub();
  const std::string scene = "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]}}";
  ASSERT_TRUE(Upload(stub, scene).ok());

  auto preset_only = ValidJob(scene);
  preset_only.mutable_settings()->set_spp(0);
  preset_only.mutable_settings()->clear_max_depth();
  preset_only.set_quality("final");
  std::string job_id;
  ASSERT_TRUE(Submit(stub, preset_only, &job_id).ok());
  auto job = cluster.GetJob(job_id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->settings().spp(), 16);
  EXPECT_EQ(job->settings().max_depth(), 8);
  EXPECT_EQ(job->settings().light_samples(), 16);
  EXPECT_EQ(job->settings().min_ray_weight(), 1.0f / 1024);

  // Explicit values win over the preset's, 0 for the cut-off too (present: off).
  auto explicit_spp = preset_only;
  explicit_spp.mutable_settings()->set_spp(2);
  explicit_spp.mutable_settings()->set_light_samples(3);
  explicit_spp.mutable_settings()->set_min_ray_weight(0.0f);
  ASSERT_TRUE(Submit(stub, explicit_spp, &job_id).ok());
  job = cluster.GetJob(job_id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->settings().spp(), 2);
  EXPECT_EQ(job->settings().max_depth(), 8);
  EXPECT_EQ(job->settings().light_samples(), 3);
  EXPECT_FALSE(job->settings().has_min_ray_weight());  // Resolved to off, sent as absent.

  // A cut-off outside [0, 1] names the field.
  auto heavy = preset_only;
  heavy.mutable_settings()->set_min_ray_weight(2.0f);
  EXPECT_STATUS(Submit(stub, heavy), INVALID_ARGUMENT,
                "settings.min_ray_weight: must be in [0, 1], got 2");

  // Without a preset, unset knobs are still an error naming the field.
  auto no_preset = preset_only;
  no_preset.clear_quality();
  EXPECT_STATUS(Submit(stub, no_preset), INVALID_ARGUMENT, "settings.spp: must be >= 1");
}

TEST(Errors, HealthAndUnavailableWhileDraining) {
  Cluster cluster({"--drain-timeout", "20"});
  auto& stub = cluster.stub();
  auto health = grpc::health::v1::Health::NewStub(
      *rpc::MakeChannel(cluster.address(), rpc::ClientSecurity::Plaintext()));
  auto serving = [&] {
    Call call;
    grpc::health::v1::HealthCheckRequest r;
    grpc::health::v1::HealthCheckResponse response;
    grpc::Status s = health->Check(&call.context, r, &response);
    return s.ok() ? int(response.status()) : -1;
  };
  EXPECT_EQ(serving(), int(grpc::health::v1::HealthCheckResponse::SERVING));
  // `tilecast health`, what container health checks run: exit 0 and the answer's name.
  int health_runs = 0;
  auto cli_health = [&](const std::string& address, std::string* output) {
    Process cli(ClientBinary(), {"health", address, "--insecure-plaintext", "--timeout", "5"},
                cluster.dir() / absl::StrCat("health-", health_runs++, ".log"));
    const int code = cli.Wait(ScaledTimeout(absl::Seconds(20))).value_or(-1);
    *output = cli.log_text();
    return code;
  };
  std::string output;
  EXPECT_EQ(cli_health(cluster.address(), &output), 0) << output;
  EXPECT_EQ(output, cluster.address() + " SERVING\n");
  // Nothing listening: exit 1 and the connection error, not a hang.
  EXPECT_EQ(cli_health("127.0.0.1:1", &output), 1) << output;
  EXPECT_TRUE(absl::StrContains(output, "127.0.0.1:1: health check failed")) << output;

  const std::string scene = "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0]}}";
  ASSERT_TRUE(Upload(stub, scene).ok());
  std::string job_id;
  ASSERT_TRUE(Submit(stub, ValidJob(scene), &job_id).ok());  // Queued: no workers.
  cluster.coordinator().Signal(SIGTERM);
  // The queued job keeps the coordinator draining (up to --drain-timeout).
  ASSERT_TRUE(WaitFor([&] { return serving() == 2; }, ScaledTimeout(absl::Seconds(5))));
  EXPECT_EQ(cli_health(cluster.address(), &output), 1) << output;
  EXPECT_EQ(output, cluster.address() + " NOT_SERVING\n");
  EXPECT_STATUS(Submit(stub, ValidJob(scene)), UNAVAILABLE,
                "coordinator is draining; submit to another coordinator");
  EXPECT_STATUS(Upload(stub, "more"), UNAVAILABLE,
                "coordinator is draining; not accepting uploads");
  // Existing jobs are still served: a worker finishes the queued job and the coordinator exits.
  client::CallOptions watch_call;
  watch_call.coordinator = cluster.address();
  watch_call.security = rpc::ClientSecurity::Plaintext();
  watch_call.wait_timeout = absl::Seconds(20);
  auto watch =
      std::async(std::launch::async, [&] { return client::Watch(watch_call, job_id, nullptr); });
  cluster.AddWorker(1);
  auto done = watch.get();
  ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
  EXPECT_EQ(done->state, "COMPLETED");
  EXPECT_EQ(cluster.coordinator().Wait(absl::Seconds(10)), 0) << cluster.Logs();
}

// Server reflection (Debian ships libgrpc++_reflection, but not its .proto): a raw
// ServerReflectionInfo call with list_services set, over the generic stub.
TEST(StandardServices, ReflectionListsOurServices) {
  Cluster cluster;
  grpc::GenericStub generic(*rpc::MakeChannel(cluster.address(), rpc::ClientSecurity::Plaintext()));
  grpc::CompletionQueue cq;
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(absl::Seconds(10)));
  auto call = generic.PrepareCall(
      &context, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag = nullptr;
  bool ok = false;
  auto step = [&](intptr_t expected) {
    EXPECT_TRUE(cq.Next(&tag, &ok));
    EXPECT_EQ(reinterpret_cast<intptr_t>(tag), expected);
    return ok;
  };
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(step(1));
  const std::string request("\x3a\x00", 2);  // ServerReflectionRequest{list_services: ""}.
  grpc::Slice slice(request);
  grpc::ByteBuffer out(&slice, 1);
  call->Write(out, reinterpret_cast<void*>(2));
  ASSERT_TRUE(step(2));
  grpc::ByteBuffer in;
  call->Read(&in, reinterpret_cast<void*>(3));
  ASSERT_TRUE(step(3));
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(in.Dump(&slices).ok());
  std::string response;
  for (const auto& s : slices) response.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_NE(response.find("tilecast.v1.RenderService"), std::string::npos);
  EXPECT_NE(response.find("tilecast.v1.WorkerService"), std::string::npos);
  EXPECT_NE(response.find("grpc.health.v1.Health"), std::string::npos);
  call->WritesDone(reinterpret_cast<void*>(4));
  step(4);
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(5));
  step(5);
  EXPECT_TRUE(status.ok()) << status.error_message();
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
}

}  // namespace
}  // namespace tilecast::testing
