// End-to-end: real coordinator and worker processes on 127.0.0.1 render scenes, and the image
// bits equal the core's local render, whatever the tile size, worker count or failures.
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "common/types/tile_codec.h"
#include "tests/integration/harness.h"
#include "worker/image/image_io.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;
using client::CallOptions;
using client::JobRequest;

CallOptions Call(const Cluster& cluster) {
  CallOptions call;
  call.coordinator = cluster.address();
  call.rpc_timeout = absl::Seconds(20);
  call.wait_timeout = absl::Seconds(90);
  return call;
}

JobRequest Job(const fs::path& scene, int w, int h, int tile, int spp = 0, int depth = -1) {
  JobRequest r;
  r.scene = scene;
  r.width = w;
  r.height = h;
  r.tile_size = tile;
  if (spp > 0) r.spp = spp;
  if (depth >= 0) r.max_depth = depth;
  r.format = "exr";
  return r;
}

// Fetches the job's EXR and compares it with the local render of the same settings.
void ExpectSameAsLocal(Cluster& cluster, const std::string& job_id, const fs::path& scene) {
  auto st = cluster.GetJob(job_id);
  ASSERT_TRUE(st.ok()) << st.status();
  ASSERT_EQ(st->state(), v1::JOB_STATE_COMPLETED) << st->error() << cluster.Logs();
  const fs::path out = cluster.dir() / absl::StrCat(job_id, ".exr");
  ASSERT_TRUE(client::FetchImage(Call(cluster), job_id, out).ok());
  auto image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  auto local = RenderLocally(scene, st->settings().width(), st->settings().height(),
                             st->settings().spp(), st->settings().max_depth());
  ASSERT_TRUE(local.ok()) << local.status();
  EXPECT_EQ(CompareBits(*local, *image), "") << job_id << " " << scene;
}

std::string SubmitOrDie(Cluster& cluster, const JobRequest& request) {
  auto job = client::Submit(Call(cluster), request);
  EXPECT_TRUE(job.ok()) << job.status();
  return job.ok() ? job->job_id : "";
}

std::vector<fs::path> SampleScenes() {
  std::vector<fs::path> scenes;
  for (const auto& e : fs::directory_iterator(SourceDir() / "scenes")) {
    if (e.path().extension() == ".json") scenes.push_back(e.path());
  }
  std::sort(scenes.begin(), scenes.end());
  return scenes;
}

// ---- Bits equal the local render for every tile size and 1 or 3 workers -----------------

struct BitsCase {
  int workers;
  int tile;  // 0: the whole image.
};

class BitsEqualLocal : public ::testing::TestWithParam<BitsCase> {};

TEST_P(BitsEqualLocal, SampleScenes) {
  const BitsCase c = GetParam();
  Cluster cluster;
  for (int i = 0; i < c.workers; ++i) cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(c.workers)) << cluster.Logs();
  std::vector<fs::path> scenes = SampleScenes();
  scenes.push_back(WriteTestScene(cluster.dir() / "own"));
  // Workers whose results were accepted, over all scenes. Counted over the whole run, not per
  // job: a 64x48 job can finish in under 100 ms, before a worker that is still fetching the
  // scene and building its BVH delivers anything (seen once on a loaded machine).
  std::set<std::string> credited_workers;
  for (const fs::path& scene : scenes) {
    const int tile = c.tile == 0 ? 64 : c.tile;
    const std::string id = SubmitOrDie(cluster, Job(scene, 64, 48, tile));
    ASSERT_FALSE(id.empty());
    auto done = cluster.WaitForJob(id, absl::Seconds(60));
    ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
    if (c.tile == 0) {
      EXPECT_EQ(done->tiles_total(), 1);
    }
    ExpectSameAsLocal(cluster, id, scene);
    for (const v1::WorkerTileCount& w : done->worker_tiles()) {
      if (w.tiles() > 0) credited_workers.insert(w.worker_id());
    }
  }
  if (c.workers == 3 && c.tile == 1) {
    EXPECT_EQ(credited_workers.size(), 3u) << "every worker should get tiles";
  }
}

INSTANTIATE_TEST_SUITE_P(TilesAndWorkers, BitsEqualLocal,
                         ::testing::Values(BitsCase{1, 1}, BitsCase{1, 16}, BitsCase{1, 64},
                                           BitsCase{1, 0}, BitsCase{3, 1}, BitsCase{3, 16},
                                           BitsCase{3, 64}, BitsCase{3, 0}),
                         [](const auto& test_info) {
                           const BitsCase& c = test_info.param;
                           return absl::StrCat(
                               c.workers, "workers_tile",
                               c.tile == 0 ? std::string("whole") : std::to_string(c.tile));
                         });

// ---- Tile precision ------------------------------------------------------------------------

// The local core render as it looks after its tiles travelled as float16.
absl::StatusOr<Image> RenderLocallyThroughFloat16(const fs::path& scene, int width, int height,
                                                  int spp, int max_depth, int light_samples = 0) {
  absl::StatusOr<Image> local = RenderLocally(scene, width, height, spp, max_depth, light_samples);
  if (!local.ok()) return local.status();
  const std::string wire = EncodeTilePixels(local->rgba, TilePrecision::kFloat16);
  if (absl::Status s = DecodeTilePixels(wire, TilePrecision::kFloat16, local->rgba); !s.ok()) {
    return s;
  }
  return local;
}

// Opens a WatchJob stream with preview tiles, 20 ms apart, bounded by a 60 s deadline.
std::unique_ptr<grpc::ClientReader<v1::WatchJobResponse>> WatchWithTiles(
    Cluster& cluster, const std::string& job_id, grpc::ClientContext* context) {
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::WatchJobRequest request;
  request.set_job_id(job_id);
  request.set_include_tiles(true);
  request.set_interval_ms(20);
  return cluster.stub().WatchJob(context, request);
}

TEST(RenderService, Float16TilesEqualTheCodecAppliedToTheLocalRenderForAnyTileSize) {
  Cluster cluster;
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2)) << cluster.Logs();
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  std::vector<Image> images;
  for (int tile : {16, 64}) {
    JobRequest request = Job(scene, 64, 48, tile, /*spp=*/2, /*depth=*/3);
    request.tile_precision = TilePrecision::kFloat16;
    const std::string id = SubmitOrDie(cluster, request);
    ASSERT_FALSE(id.empty());
    auto done = cluster.WaitForJob(id, absl::Seconds(60));
    ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
    ASSERT_EQ(done->state(), v1::JOB_STATE_COMPLETED) << done->error() << cluster.Logs();
    EXPECT_EQ(done->tile_precision(), v1::TILE_PRECISION_FLOAT16);
    const fs::path out = cluster.dir() / absl::StrCat(id, ".exr");
    ASSERT_TRUE(client::FetchImage(Call(cluster), id, out).ok());
    auto image = ReadImage(out);
    ASSERT_TRUE(image.ok()) << image.status();
    images.push_back(*std::move(image));
  }
  auto expected = RenderLocallyThroughFloat16(scene, 64, 48, 2, 3);
  ASSERT_TRUE(expected.ok()) << expected.status();
  EXPECT_EQ(CompareBits(*expected, images[0]), "") << "tile 16";
  EXPECT_EQ(CompareBits(*expected, images[1]), "") << "tile 64";
  EXPECT_EQ(CompareBits(images[0], images[1]), "") << "float16 images depend on the tile size";
  // Not vacuous: the float16 rounding is visible against the exact render.
  auto exact = RenderLocally(scene, 64, 48, 2, 3);
  ASSERT_TRUE(exact.ok());
  EXPECT_NE(CompareBits(*exact, images[0]), "");
}

TEST(RenderService, Float16PreviewTilesHaveHalfTheBytes) {
  Cluster cluster;
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  JobRequest job = Job(scene, 32, 24, 8);
  job.tile_precision = TilePrecision::kFloat16;
  const std::string id = SubmitOrDie(cluster, job);
  grpc::ClientContext context;
  auto reader = WatchWithTiles(cluster, id, &context);
  v1::WatchJobResponse message;
  int64_t preview_pixels = 0;
  while (reader->Read(&message)) {
    for (const auto& t : message.tiles()) {
      const int64_t pixels =
          int64_t(t.rect().x1() - t.rect().x0()) * (t.rect().y1() - t.rect().y0());
      preview_pixels += pixels;
      EXPECT_EQ(t.rgba().size(), size_t(pixels * 8));
    }
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(message.status().state(), v1::JOB_STATE_COMPLETED);
  EXPECT_EQ(preview_pixels, 32 * 24);
}

// ---- Failures ---------------------------------------------------------------------------

TEST(RenderService, SigkillAndSigstopMidJobStillCompleteWithSameBits) {
  Cluster cluster({"--heartbeat-timeout", "1"});
  for (int i = 0; i < 3; ++i) cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(3)) << cluster.Logs();
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  const std::string id = SubmitOrDie(cluster, Job(scene, 256, 192, 8, 32));
  ASSERT_TRUE(WaitFor(
      [&] {
        auto st = cluster.GetJob(id);
        return st.ok() && st->tiles_done() >= st->tiles_total() / 10;
      },
      absl::Seconds(30)));
  auto st = cluster.GetJob(id);
  ASSERT_TRUE(st.ok());
  ASSERT_LT(st->tiles_done(), st->tiles_total()) << "job too short to test failures";
  cluster.worker(0).Signal(SIGKILL);
  cluster.worker(1).Signal(SIGSTOP);
  auto done = cluster.WaitForJob(id, absl::Seconds(90));
  ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
  ExpectSameAsLocal(cluster, id, scene);
  // Both are gone from the coordinator: one by its broken stream, one by its missed heartbeat.
  EXPECT_TRUE(WaitFor(
      [&] {
        auto w = cluster.ListWorkers();
        return w.ok() && w->workers_size() == 1 && w->stats().workers_lost() == 2;
      },
      absl::Seconds(5)))
      << cluster.ListWorkers()->DebugString();
  cluster.worker(1).Signal(SIGCONT);
}

TEST(RenderService, WorkerStartedMidJobReceivesTiles) {
  Cluster cluster;
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  const std::string id = SubmitOrDie(cluster, Job(scene, 128, 96, 8, 16));
  ASSERT_TRUE(cluster.WaitForFirstTile(id));
  cluster.AddWorker(1);
  auto done = cluster.WaitForJob(id, absl::Seconds(90));
  ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
  bool late_worker_helped = false;
  for (const auto& w : done->worker_tiles())
    late_worker_helped |= w.worker_id() == "w-2" && w.tiles() > 0;
  EXPECT_TRUE(late_worker_helped) << done->DebugString();
  ExpectSameAsLocal(cluster, id, scene);
}

TEST(RenderService, TwoJobsBothCompleteHigherPriorityFirst) {
  Cluster cluster;
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  JobRequest low = Job(scene, 128, 96, 8, 8);
  low.priority = 0;
  JobRequest high = Job(scene, 64, 48, 8, 8);
  high.priority = 10;
  const std::string low_id = SubmitOrDie(cluster, low);
  const std::string high_id = SubmitOrDie(cluster, high);
  // No worker yet: both wait in the queue, visibly, the high-priority job first.
  auto low_st = cluster.GetJob(low_id);
  auto high_st = cluster.GetJob(high_id);
  ASSERT_TRUE(low_st.ok() && high_st.ok());
  EXPECT_EQ(low_st->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(high_st->queue_position(), 0);
  EXPECT_EQ(low_st->queue_position(), 1);
  cluster.AddWorker(2);
  auto low_done = cluster.WaitForJob(low_id, absl::Seconds(90));
  auto high_done = cluster.WaitForJob(high_id, absl::Seconds(90));
  ASSERT_TRUE(low_done.ok() && high_done.ok()) << cluster.Logs();
  EXPECT_EQ(low_done->state(), v1::JOB_STATE_COMPLETED);
  EXPECT_EQ(high_done->state(), v1::JOB_STATE_COMPLETED);
  const auto end = [](const v1::JobStatus& s) {
    return absl::FromUnixSeconds(s.end_time().seconds()) + absl::Nanoseconds(s.end_time().nanos());
  };
  EXPECT_LT(end(*high_done), end(*low_done));
  ExpectSameAsLocal(cluster, high_id, scene);
}

TEST(RenderService, CancelStopsWorkOnWorkers) {
  Cluster cluster;
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  const std::string id = SubmitOrDie(cluster, Job(scene, 320, 240, 16, 64));
  ASSERT_TRUE(cluster.WaitForFirstTile(id));
  auto cancelled = client::Cancel(Call(cluster), id);
  ASSERT_TRUE(cancelled.ok()) << cancelled.status();
  EXPECT_EQ(cancelled->state, "CANCELLED");
  auto rendered = [&] {
    int64_t n = 0;
    auto w = cluster.ListWorkers();
    for (const auto& worker : w->workers()) n += worker.counters().tiles_rendered();
    return n;
  };
  // Nothing is in flight any more, and after a heartbeat or two the counters stop moving.
  ASSERT_TRUE(WaitFor(
      [&] {
        auto w = cluster.ListWorkers();
        int in_flight = 0;
        for (const auto& worker : w->workers()) in_flight += worker.tiles_in_flight();
        return in_flight == 0;
      },
      absl::Seconds(5)));
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  const int64_t before = rendered();
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  EXPECT_EQ(rendered(), before);
  auto st = cluster.GetJob(id);
  EXPECT_LT(before, st->tiles_total());
  EXPECT_EQ(st->state(), v1::JOB_STATE_CANCELLED);
}

TEST(RenderService, RepeatedJobUploadsNothingAndBuildsNoBvh) {
  Cluster cluster;
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  const fs::path scene = SourceDir() / "scenes" / "mesh_scene.json";
  auto first = client::Submit(Call(cluster), Job(scene, 64, 48, 8));
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_GT(first->upload.files_uploaded, 1);  // The scene and its mesh.
  ASSERT_TRUE(cluster.WaitForJob(first->job_id).ok());
  auto totals = [&](int64_t* builds, int64_t* fetched, int64_t* rendered) {
    *builds = *fetched = *rendered = 0;
    auto w = cluster.ListWorkers();
    for (const auto& worker : w->workers()) {
      *builds += worker.counters().scene_builds();
      *fetched += worker.counters().files_fetched();
      *rendered += worker.counters().tiles_rendered();
    }
    return *w;
  };
  int64_t builds = 0, fetched = 0, rendered = 0;
  // Heartbeats carry the counters; wait until both workers reported their first job's tiles.
  ASSERT_TRUE(WaitFor(
      [&] {
        totals(&builds, &fetched, &rendered);
        return rendered >= 48 && builds == 2;
      },
      absl::Seconds(10)));
  const auto before = totals(&builds, &fetched, &rendered).stats();

  auto second = client::Submit(Call(cluster), Job(scene, 64, 48, 16, 2));
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(second->upload.files_uploaded, 0);
  ASSERT_TRUE(cluster.WaitForJob(second->job_id).ok());
  int64_t builds2 = 0, fetched2 = 0, rendered2 = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        totals(&builds2, &fetched2, &rendered2);
        return rendered2 >= rendered + 12;
      },
      absl::Seconds(10)));
  const auto after = totals(&builds2, &fetched2, &rendered2).stats();
  EXPECT_EQ(after.files_uploaded(), before.files_uploaded());
  EXPECT_EQ(after.bytes_uploaded(), before.bytes_uploaded());
  EXPECT_EQ(after.files_served(), before.files_served());
  EXPECT_EQ(builds2, builds) << "the second job rebuilt a BVH";
  EXPECT_EQ(fetched2, fetched) << "the second job transferred files";
  ExpectSameAsLocal(cluster, second->job_id, scene);
}

TEST(RenderService, WorkerDrainsOnSigterm) {
  Cluster cluster;
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  const std::string id = SubmitOrDie(cluster, Job(scene, 128, 96, 8, 16));
  ASSERT_TRUE(cluster.WaitForFirstTile(id));
  cluster.worker(0).Signal(SIGTERM);
  EXPECT_EQ(cluster.worker(0).Wait(absl::Seconds(30)), 0) << cluster.Logs();
  auto done = cluster.WaitForJob(id, absl::Seconds(90));
  ASSERT_TRUE(done.ok()) << done.status();
  ExpectSameAsLocal(cluster, id, scene);
  EXPECT_EQ(cluster.ListWorkers()->stats().workers_lost(), 0);
}

TEST(RenderService, WatchStreamsProgressAndPreviewTiles) {
  Cluster cluster;
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const std::string id = SubmitOrDie(cluster, Job(scene, 64, 48, 8));
  grpc::ClientContext context;
  auto reader = WatchWithTiles(cluster, id, &context);
  v1::WatchJobResponse message;
  ASSERT_TRUE(reader->Read(&message));
  EXPECT_EQ(message.status().state(), v1::JOB_STATE_QUEUED);  // No worker yet.
  EXPECT_EQ(message.status().queue_position(), 0);
  cluster.AddWorker(1);
  int64_t preview_pixels = 0;
  int messages = 0;
  v1::JobStatus last;
  while (reader->Read(&message) && messages < 100000) {
    ++messages;
    for (const auto& t : message.tiles()) {
      preview_pixels += int64_t(t.rect().x1() - t.rect().x0()) * (t.rect().y1() - t.rect().y0());
      EXPECT_EQ(t.rgba().size(),
                size_t((t.rect().x1() - t.rect().x0()) * (t.rect().y1() - t.rect().y0()) * 16));
    }
    last = message.status();
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(last.state(), v1::JOB_STATE_COMPLETED);
  EXPECT_EQ(preview_pixels, 64 * 48);  // Every tile once.
  EXPECT_EQ(last.tiles_done(), last.tiles_total());
  EXPECT_GT(last.rays_per_second(), 0);
  ASSERT_EQ(last.worker_tiles_size(), 1);
  EXPECT_EQ(last.worker_tiles(0).tiles(), last.tiles_total());
}

// ---- The CLI binary ---------------------------------------------------------------------

int RunCli(const std::vector<std::string>& args, const fs::path& log) {
  Process p(ClientBinary(), args, log);
  return p.Wait(absl::Seconds(120)).value_or(-1);
}

TEST(Cli, SubmitWritesTheImageAndRenderMatchesTheCore) {
  Cluster cluster;
  cluster.AddWorker(2);
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const fs::path out = cluster.dir() / "submitted.exr";
  ASSERT_EQ(RunCli({"submit", scene.string(), "--coordinator", cluster.address(), "-o",
                    out.string(), "--tile", "16"},
                   cluster.dir() / "cli.log"),
            0);
  auto image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  auto local = RenderLocally(scene, 64, 48, 2, 3);
  ASSERT_TRUE(local.ok());
  EXPECT_EQ(CompareBits(*local, *image), "");

  const fs::path embedded = cluster.dir() / "embedded.exr";
  ASSERT_EQ(RunCli({"render", scene.string(), "-o", embedded.string(), "--threads", "2"},
                   cluster.dir() / "render.log"),
            0);
  auto image2 = ReadImage(embedded);
  ASSERT_TRUE(image2.ok());
  EXPECT_EQ(CompareBits(*local, *image2), "");

  EXPECT_NE(RunCli({"render", (cluster.dir() / "missing.json").string()}, cluster.dir() / "a.log"),
            0);
  EXPECT_NE(RunCli({"render", scene.string(), "--size", "0x5"}, cluster.dir() / "b.log"), 0);
  EXPECT_NE(
      RunCli({"status", "job-424242", "--coordinator", cluster.address()}, cluster.dir() / "c.log"),
      0);
  EXPECT_EQ(RunCli({"workers", "--coordinator", cluster.address()}, cluster.dir() / "d.log"), 0);
  EXPECT_EQ(RunCli({"--help"}, cluster.dir() / "e.log"), 0);
}

TEST(Cli, QualityPresetSetsTheKnobsItWasNotGiven) {
  const fs::path dir = fs::path(::testing::TempDir()) / absl::StrCat("tilecast-quality-", getpid());
  fs::create_directories(dir);
  const fs::path scene = WriteTestScene(dir / "scene");
  // draft = spp 1, max_depth 2, light_samples 1 (worker/core/quality_presets.cpp); --spp
  // overrides its spp.
  const fs::path out = dir / "draft.exr";
  ASSERT_EQ(RunCli({"render", scene.string(), "-o", out.string(), "--quality", "draft", "--spp",
                    "2", "--threads", "2"},
                   dir / "draft.log"),
            0);
  auto image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  auto local = RenderLocally(scene, 64, 48, /*spp=*/2, /*max_depth=*/2, /*light_samples=*/1);
  ASSERT_TRUE(local.ok());
  EXPECT_EQ(CompareBits(*local, *image), "");

  EXPECT_EQ(RunCli({"render", scene.string(), "-o", (dir / "x.exr").string(), "--quality", "ultra"},
                   dir / "ultra.log"),
            105);  // CLI11's validation-error exit code.
  std::ifstream log(dir / "ultra.log");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("quality: unknown preset \"ultra\""), std::string::npos) << text;
  fs::remove_all(dir);
}

TEST(Cli, TilePrecisionFlagSelectsFloat16AndRejectsUnknownNames) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / absl::StrCat("tilecast-precision-", getpid());
  fs::create_directories(dir);
  const fs::path scene = WriteTestScene(dir / "scene");
  const fs::path out = dir / "half.exr";
  ASSERT_EQ(RunCli({"render", scene.string(), "-o", out.string(), "--tile-precision", "float16",
                    "--threads", "2"},
                   dir / "half.log"),
            0);
  auto image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  auto expected = RenderLocallyThroughFloat16(scene, 64, 48, 2, 3);
  ASSERT_TRUE(expected.ok());
  EXPECT_EQ(CompareBits(*expected, *image), "");

  EXPECT_EQ(
      RunCli({"render", scene.string(), "-o", (dir / "x.exr").string(), "--tile-precision", "fp8"},
             dir / "fp8.log"),
      105);  // CLI11's validation-error exit code.
  std::ifstream log(dir / "fp8.log");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("--tile-precision"), std::string::npos) << text;
  EXPECT_NE(text.find("fp8"), std::string::npos) << text;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tilecast::testing
