// End to end against real processes on 127.0.0.1: SubmitJob through a raw stub refuses bundle
// paths outside the bundle and sizes that lie, --max-bundle-mb counts the stored bytes, and a
// scene naming a file outside its folder fails the same way on the worker and in the CLI
// whether that file exists or not.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "tests/integration/harness.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

void AddFile(v1::SubmitJobRequest* r, const std::string& path, const std::string& data,
             int64_t declared_size) {
  v1::BundleFile* f = r->mutable_bundle()->add_files();
  f->set_path(path);
  f->set_digest(rpc::Sha256Hex(data));
  f->set_size_bytes(declared_size);
}

v1::SubmitJobRequest Job(const std::string& scene_text) {
  v1::SubmitJobRequest r;
  r.mutable_bundle()->set_scene_path("scene.json");
  AddFile(&r, "scene.json", scene_text, int64_t(scene_text.size()));
  r.mutable_settings()->set_width(32);
  r.mutable_settings()->set_height(24);
  r.mutable_settings()->set_spp(1);
  r.mutable_settings()->set_max_depth(1);
  r.set_tile_size(16);
  r.set_format(v1::IMAGE_FORMAT_EXR);
  return r;
}

#define EXPECT_STATUS(expr, code, message)                                    \
  do {                                                                        \
    const grpc::Status s_ = (expr);                                           \
    EXPECT_EQ(s_.error_code(), grpc::StatusCode::code) << s_.error_message(); \
    EXPECT_EQ(s_.error_message(), (message));                                 \
  } while (0)

const std::string kScene = R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]}})";

TEST(ConfinementSubmit, PathsOutsideTheBundleAreRefused) {
  Cluster cluster;
  auto& stub = cluster.stub();
  ASSERT_TRUE(Upload(stub, kScene).ok());
  const struct {
    std::string path, reason;
  } forged[] = {
      {"/etc/passwd", "not absolute"},
      {"../escape.json", "no '..' parts"},
      {"meshes/../../escape.json", "no '..' parts"},
      {"./scene.json", "no '.' parts"},
      {"meshes//a.obj", "no empty parts: no '//' and no trailing '/'"},
      {"meshes\\a.obj", "'/'-separated, no '\\'"},
  };
  for (const auto& f : forged) {
    v1::SubmitJobRequest r = Job(kScene);
    r.mutable_bundle()->mutable_files(0)->set_path(f.path);
    r.mutable_bundle()->set_scene_path(f.path);
    const std::string quoted = absl::StrReplaceAll(f.path, {{"\\", "\\\\"}});
    EXPECT_STATUS(Submit(stub, r), INVALID_ARGUMENT,
                  absl::StrCat("bundle.files[0].path: \"", quoted,
                               "\" must be a relative path inside the bundle (", f.reason, ")"));
  }
  v1::SubmitJobRequest r = Job(kScene);
  r.mutable_bundle()->mutable_files(0)->set_path(std::string(1025, 'a'));
  EXPECT_STATUS(Submit(stub, r), INVALID_ARGUMENT,
                "bundle.files[0].path: 1025 bytes is longer than the limit of 1024 bytes");
  r = Job(kScene);
  r.mutable_bundle()->set_scene_path("../scene.json");
  EXPECT_STATUS(Submit(stub, r), INVALID_ARGUMENT,
                "bundle.scene_path: \"../scene.json\" is not one of bundle.files");
  EXPECT_EQ(cluster.Stats().jobs_submitted(), 0);
}

TEST(ConfinementSubmit, TheBundleLimitCountsStoredBytesNotDeclaredOnes) {
  Cluster cluster({"--max-bundle-mb", "1"});
  auto& stub = cluster.stub();
  const std::string big_a(600 << 10, 'a'), big_b(600 << 10, 'b');
  ASSERT_TRUE(Upload(stub, kScene).ok());
  ASSERT_TRUE(Upload(stub, big_a).ok());
  ASSERT_TRUE(Upload(stub, big_b).ok());
  const int64_t total = int64_t(kScene.size()) + 2 * (600 << 10);

  // Declared 0, or any size other than the stored one: refused, naming the file.
  for (const int64_t lie : {int64_t(0), int64_t(1), int64_t((600 << 10) + 1)}) {
    v1::SubmitJobRequest r = Job(kScene);
    AddFile(&r, "a.bin", big_a, int64_t(big_a.size()));
    AddFile(&r, "b.bin", big_b, lie);
    EXPECT_STATUS(Submit(stub, r), INVALID_ARGUMENT,
                  absl::StrCat("bundle.files[2].size_bytes: declared ", lie,
                               " bytes, the stored file has ", 600 << 10));
  }
  // Honest sizes over the limit.
  v1::SubmitJobRequest r = Job(kScene);
  AddFile(&r, "a.bin", big_a, int64_t(big_a.size()));
  AddFile(&r, "b.bin", big_b, int64_t(big_b.size()));
  EXPECT_STATUS(Submit(stub, r), RESOURCE_EXHAUSTED,
                absl::StrCat("bundle: ", total,
                             " bytes exceeds the coordinator's limit of 1048576 bytes per scene "
                             "(--max-bundle-mb)"));
  // The same blob twice is placed twice on a worker: it counts twice.
  r = Job(kScene);
  AddFile(&r, "a.bin", big_a, int64_t(big_a.size()));
  AddFile(&r, "again.bin", big_a, int64_t(big_a.size()));
  EXPECT_EQ(Submit(stub, r).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // Under the limit: accepted.
  r = Job(kScene);
  AddFile(&r, "a.bin", big_a, int64_t(big_a.size()));
  EXPECT_TRUE(Submit(stub, r).ok());
  EXPECT_EQ(cluster.Stats().jobs_submitted(), 1);
}

// The attacker's scene names a mesh outside its folder and goes to the coordinator through a
// raw stub (past the CLI's check). The worker must fail the job without reading the file, with
// the same message whether the file exists or not; the CLI refuses the scene before upload with
// that message too.
TEST(ConfinementSubmit, AMeshOutsideTheSceneFailsAlikeWhetherOrNotItExists) {
  Cluster cluster;
  cluster.AddWorker();
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  auto& stub = cluster.stub();
  const fs::path outside = cluster.dir() / "outside";
  fs::create_directories(outside);
  std::ofstream(outside / "secret.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

  std::string job_errors[2], cli_outputs[2];
  int i = 0;
  for (const std::string name : {"secret.obj", "absent.obj"}) {
    for (const std::string& written : {(outside / name).string(), "../outside/" + name}) {
      const std::string scene = absl::StrCat(
          R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]},
              "materials": {"white": {"diffuse": 0.8}},
              "objects": [{"type": "mesh", "file": ")",
          written, R"(", "material": "white"}]})");
      const std::string refusal = absl::StrCat(
          "objects[0].file: \"", written, "\" must be a relative path inside the scene's folder");
      ASSERT_TRUE(Upload(stub, scene).ok());
      std::string job_id;
      ASSERT_TRUE(Submit(stub, Job(scene), &job_id).ok());
      const absl::StatusOr<v1::JobStatus> done = cluster.WaitForJob(job_id, absl::Seconds(30));
      ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
      EXPECT_EQ(done->state(), v1::JOB_STATE_FAILED);
      EXPECT_TRUE(absl::StrContains(done->error(), refusal)) << done->error();

      const fs::path scene_dir = cluster.dir() / absl::StrCat("scene-", i, "-", name);
      fs::create_directories(scene_dir);
      std::ofstream(scene_dir / "scene.json") << scene;
      std::string output;
      EXPECT_EQ(cluster.RunCli({"submit", (scene_dir / "scene.json").string(), "-o",
                                (cluster.dir() / "out.exr").string()},
                               &output),
                1);
      EXPECT_TRUE(absl::StrContains(output, refusal)) << output;
      if (absl::StartsWith(written, "../")) {
        // Log lines (timestamped) aside, what the user reads must not depend on the file.
        const auto anonymous = [](const std::string& text) {
          std::string said;
          for (absl::string_view line : absl::StrSplit(text, '\n')) {
            if (!absl::StartsWith(line, "ts=")) absl::StrAppend(&said, line, "\n");
          }
          return absl::StrReplaceAll(said, {{"secret", "NAME"}, {"absent", "NAME"}});
        };
        job_errors[i] = anonymous(done->error());
        cli_outputs[i] = anonymous(output);
      }
    }
    ++i;
  }
  EXPECT_EQ(job_errors[0], job_errors[1]);
  EXPECT_EQ(cli_outputs[0], cli_outputs[1]);
  EXPECT_EQ(cluster.Stats().jobs_submitted(), 4);  // The CLI submitted none.
}

}  // namespace
}  // namespace tilecast::testing
