// The worker's scene cache fed forged assignments, as from a coordinator (or anything pretending
// to be one on the plaintext channel): paths that would leave --cache-dir are refused before
// anything is fetched or written, and fetched bytes must match the declared size and digest.
// A fake coordinator serves FetchBlob on 127.0.0.1; BundleSceneBuilder is the worker's own code.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <map>
#include <string>

#include "common/rpc/digest.h"
#include "tests/integration/harness.h"
#include "worker/scene_provider.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

const std::string kScene = R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]}})";

// Serves the blobs it holds, or for a digest in `replacements` other bytes than those it names.
class FakeCoordinator final : public v1::WorkerService::Service {
 public:
  std::map<std::string, std::string> blobs, replacements;
  std::atomic<int> fetches{0};

  grpc::Status FetchBlob(grpc::ServerContext*, const v1::FetchBlobRequest* request,
                         grpc::ServerWriter<v1::FetchBlobResponse>* writer) override {
    ++fetches;
    auto it = replacements.find(request->digest());
    if (it == replacements.end()) it = blobs.find(request->digest());
    if (it == blobs.end()) return grpc::Status(grpc::StatusCode::NOT_FOUND, "no such blob");
    v1::FetchBlobResponse chunk;
    chunk.set_size_bytes(int64_t(it->second.size()));
    chunk.set_data(it->second);
    writer->Write(chunk);
    return grpc::Status::OK;
  }
};

class ConfinementWorkerCache : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_ = MakeTempDir("confinement-cache");
    cache_ = tmp_ / "work" / "cache";
    // The folders the worker creates at start (worker.cpp).
    fs::create_directories(cache_ / "files");
    fs::create_directories(cache_ / "bundles");
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(&coordinator_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(port, 0);
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port),
                                   grpc::InsecureChannelCredentials());
    stub_ = v1::WorkerService::NewStub(channel_);
    builder_ = std::make_unique<worker::BundleSceneBuilder>(stub_.get(), cache_, absl::Seconds(10));
    coordinator_.blobs[rpc::Sha256Hex(kScene)] = kScene;
  }
  void TearDown() override {
    server_->Shutdown();
    fs::remove_all(tmp_);
  }

  // A job whose one file is the scene, stored under `path`, declared `size` bytes.
  static worker::SceneRequest Job(const std::string& path, int64_t size = int64_t(kScene.size())) {
    worker::SceneRequest request;
    request.job_id = "job-1";
    request.bundle.set_scene_path(path);
    v1::BundleFile* f = request.bundle.add_files();
    f->set_path(path);
    f->set_digest(rpc::Sha256Hex(kScene));
    f->set_size_bytes(size);
    request.digest = rpc::BundleDigest(request.bundle);
    return request;
  }
  // Every file and folder under the test's temp dir but the cache's own folders.
  std::vector<std::string> WrittenAnywhere() const {
    std::vector<std::string> found;
    for (const auto& entry : fs::recursive_directory_iterator(tmp_)) {
      if (entry.path() != tmp_ / "work" && entry.path() != cache_ &&
          entry.path() != cache_ / "files" && entry.path() != cache_ / "bundles") {
        found.push_back(entry.path().lexically_relative(tmp_).string());
      }
    }
    return found;
  }

  fs::path tmp_, cache_;
  FakeCoordinator coordinator_;
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::WorkerService::Stub> stub_;
  std::unique_ptr<worker::BundleSceneBuilder> builder_;
};

TEST_F(ConfinementWorkerCache, AnHonestBundleIsLaidOutInsideTheCache) {
  const worker::SceneRequest job = Job("scenes/scene.json");
  const absl::StatusOr<worker::SceneCache::Built> built = builder_->Build(job);
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_TRUE(fs::is_regular_file(cache_ / "bundles" / job.digest / "scenes" / "scene.json"));
  EXPECT_EQ(coordinator_.fetches.load(), 1);
}

TEST_F(ConfinementWorkerCache, ForgedPathsAreRefusedAndNothingIsWritten) {
  const std::string outside = (tmp_ / "escaped.json").string();
  const struct {
    std::string path, reason;
  } forged[] = {
      {"../../../../escaped.json", "no '..' parts"},
      {"scene/../../../../../escaped.json", "no '..' parts"},
      {outside, "not absolute"},
      {"./scene.json", "no '.' parts"},
      {"a//scene.json", "no empty parts: no '//' and no trailing '/'"},
  };
  for (const auto& f : forged) {
    const absl::StatusOr<worker::SceneCache::Built> built = builder_->Build(Job(f.path));
    EXPECT_EQ(built.status().code(), absl::StatusCode::kInvalidArgument) << f.path;
    EXPECT_EQ(built.status().message(), "JobSpec.bundle.files[0].path: \"" + f.path +
                                            "\" must be a relative path inside the bundle (" +
                                            f.reason + ")");
  }
  EXPECT_EQ(coordinator_.fetches.load(), 0);
  EXPECT_EQ(WrittenAnywhere(), std::vector<std::string>{});
}

TEST_F(ConfinementWorkerCache, AForgedScenePathOrBundleDigestIsRefused) {
  worker::SceneRequest job = Job("scene.json");
  job.bundle.set_scene_path("../../../escaped.json");
  job.digest = rpc::BundleDigest(job.bundle);
  EXPECT_EQ(builder_->Build(job).status().message(),
            "JobSpec.bundle.scene_path: \"../../../escaped.json\" is not one of bundle.files");
  job = Job("scene.json");
  job.digest = "../../../escaped";
  EXPECT_EQ(builder_->Build(job).status().message(),
            "JobSpec.bundle_digest: not a lowercase hex SHA-256");
  job = Job("scene.json");
  job.digest = rpc::Sha256Hex("another bundle");
  EXPECT_EQ(builder_->Build(job).status().message(),
            "JobSpec.bundle_digest: does not match bundle.files");
  EXPECT_EQ(coordinator_.fetches.load(), 0);
  EXPECT_EQ(WrittenAnywhere(), std::vector<std::string>{});
}

TEST_F(ConfinementWorkerCache, FetchedBytesMustMatchTheDeclaredSizeAndDigest) {
  // Declared smaller than what arrives: the download stops, nothing is kept.
  const absl::Status smaller = builder_->Build(Job("scene.json", 10)).status();
  EXPECT_EQ(smaller.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(smaller.message(),
            "fetching \"scene.json\": received more than 10 bytes, size_bytes is 10");
  // Declared larger.
  const absl::Status larger = builder_->Build(Job("scene.json", 1000)).status();
  EXPECT_EQ(larger.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(larger.message(), "fetching \"scene.json\": received " + std::to_string(kScene.size()) +
                                  " bytes, size_bytes is 1000");
  // Other bytes of the right size under the file's digest.
  coordinator_.replacements[rpc::Sha256Hex(kScene)] = std::string(kScene.size(), ' ');
  const absl::Status swapped = builder_->Build(Job("scene.json")).status();
  EXPECT_EQ(swapped.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(swapped.message(), "fetching \"scene.json\": digest mismatch");
  EXPECT_EQ(coordinator_.fetches.load(), 3);
  EXPECT_FALSE(fs::exists(cache_ / "files" / rpc::Sha256Hex(kScene)));
  for (const auto& entry : fs::recursive_directory_iterator(cache_)) {
    EXPECT_FALSE(entry.is_regular_file()) << entry.path();
  }
}

TEST_F(ConfinementWorkerCache, AFileLargerThanTheDiskBoundIsRefusedBeforeItIsFetched) {
  // A 1 MiB bound, and a file declared (and served) larger: nothing is fetched or written.
  const std::string big(1536 * 1024, ' ');
  coordinator_.blobs[rpc::Sha256Hex(big)] = big;
  worker::BundleSceneBuilder bounded(stub_.get(), cache_, absl::Seconds(10), 1 << 20);
  worker::SceneRequest job = Job("scene.json");
  v1::BundleFile* f = job.bundle.add_files();
  f->set_path("meshes/big.obj");
  f->set_digest(rpc::Sha256Hex(big));
  f->set_size_bytes(int64_t(big.size()));
  job.digest = rpc::BundleDigest(job.bundle);
  const absl::Status s = bounded.Build(job).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(s.message(), "worker cache \"" + cache_.string() +
                             "\": \"meshes/big.obj\" (1572864 bytes) does not fit within "
                             "--disk-cache-mb 1 (1048576 bytes): 4096 bytes are held by the "
                             "scenes being built; raise --disk-cache-mb");
  EXPECT_EQ(coordinator_.fetches.load(), 1);  // The scene file only.
  EXPECT_FALSE(fs::exists(cache_ / "files" / rpc::Sha256Hex(big)));
  EXPECT_EQ(bounded.disk().bytes(), 4096);  // The scene file, kept for next time.
}

}  // namespace
}  // namespace tilecast::testing
