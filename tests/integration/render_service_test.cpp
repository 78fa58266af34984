// End-to-end: real coordinator and worker processes on 127.0.0.1 render scenes, and the image
// bits equal the core's local render, whatever the tile size, worker count or failures.
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "common/types/tile_codec.h"
#include "common/wire/wire.h"
#include "tests/integration/harness.h"
#include "worker/image/image_io.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;
using client::CallOptions;
using client::JobRequest;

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

int64_t CeilDiv(int64_t a, int64_t b) { return (a + b - 1) / b; }

// ---- Bits equal the local render for every tile size and 1 or 3 workers -----------------

// 67x45 is prime-ish on purpose: every tile size below leaves ragged right and bottom tiles.
constexpr int kWidth = 67;
constexpr int kHeight = 45;
// The coordinator's --default-tile in these tests: not the built-in 32, and ragged here too.
constexpr int kDefaultTile = 20;
// Non-default sampling knobs, so that a service dropping them is caught. The test scene's area
// light takes 4 samples; 9 (a 3x3 grid) differs from it (3 would round up to the same 2x2).
constexpr uint32_t kSeed = 7;
constexpr int kLightSamples = 9;

enum class TileChoice { kOne, kSixteen, kWholeImage, kCoordinatorDefault };

struct BitsCase {
  int workers;
  TileChoice tile;
};

std::string TileChoiceName(TileChoice t) {
  switch (t) {
    case TileChoice::kOne:
      return "1";
    case TileChoice::kSixteen:
      return "16";
    case TileChoice::kWholeImage:
      return "whole";
    case TileChoice::kCoordinatorDefault:
      return "default";
  }
  return "?";
}

class BitsEqualLocal : public ::testing::TestWithParam<BitsCase> {};

TEST_P(BitsEqualLocal, SampleScenes) {
  const BitsCase c = GetParam();
  Cluster cluster({"--default-tile", std::to_string(kDefaultTile)});
  for (int i = 0; i < c.workers; ++i) cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(c.workers)) << cluster.Logs();
  std::vector<fs::path> scenes = SampleScenes();
  scenes.push_back(WriteTestScene(cluster.dir() / "own"));
  int requested_tile = 0;  // 0: the request leaves the tile size to the coordinator.
  int expected_tile = kDefaultTile;
  switch (c.tile) {
    case TileChoice::kOne:
      requested_tile = expected_tile = 1;
      break;
    case TileChoice::kSixteen:
      requested_tile = expected_tile = 16;
      break;
    case TileChoice::kWholeImage:
      requested_tile = expected_tile = 80;  // >= max(width, height): one tile.
      break;
    case TileChoice::kCoordinatorDefault:
      break;
  }
  const int64_t expected_tiles = CeilDiv(kWidth, expected_tile) * CeilDiv(kHeight, expected_tile);
  // Workers whose results were accepted, over all scenes. Counted over the whole run, not per
  // job: a small job can finish in under 100 ms, before a worker that is still fetching the
  // scene and building its BVH delivers anything (seen once on a loaded machine).
  std::set<std::string> credited_workers;
  for (const fs::path& scene : scenes) {
    JobRequest request = Job(scene, kWidth, kHeight, requested_tile);
    request.seed = kSeed;
    request.light_samples = kLightSamples;
    const std::string id = SubmitOrDie(cluster, request);
    ASSERT_FALSE(id.empty());
    auto done = cluster.WaitForJob(id, absl::Seconds(60));
    ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
    EXPECT_EQ(done->tile_size(), expected_tile) << scene;
    EXPECT_EQ(done->tiles_total(), expected_tiles) << scene;
    EXPECT_EQ(done->settings().seed(), kSeed) << scene;
    EXPECT_EQ(done->settings().light_samples(), kLightSamples) << scene;
    ExpectSameAsLocal(cluster, id, scene);
    int64_t credited = 0;
    for (const v1::WorkerTileCount& w : done->worker_tiles()) {
      credited += w.tiles();
      if (w.tiles() > 0) credited_workers.insert(w.worker_id());
    }
    EXPECT_EQ(credited, done->tiles_total()) << "every tile is credited to exactly one worker";
  }
  // One tile per job cannot spread over three workers; every other case has tiles to share.
  if (c.workers == 3 && c.tile != TileChoice::kWholeImage) {
    EXPECT_EQ(credited_workers.size(), 3u) << "every worker should get tiles";
  }
}

INSTANTIATE_TEST_SUITE_P(
    TilesAndWorkers, BitsEqualLocal,
    ::testing::Values(BitsCase{1, TileChoice::kOne}, BitsCase{1, TileChoice::kSixteen},
                      BitsCase{1, TileChoice::kWholeImage},
                      BitsCase{1, TileChoice::kCoordinatorDefault}, BitsCase{3, TileChoice::kOne},
                      BitsCase{3, TileChoice::kSixteen}, BitsCase{3, TileChoice::kWholeImage},
                      BitsCase{3, TileChoice::kCoordinatorDefault}),
    [](const auto& test_info) {
      const BitsCase& c = test_info.param;
      return absl::StrCat(c.workers, "workers_tile", TileChoiceName(c.tile));
    });

// The comparisons above would be vacuous if the seed and light samples changed nothing.
TEST(RenderService, SeedAndLightSamplesChangeTheLocalRender) {
  const fs::path dir = MakeTempDir("knobs");
  const fs::path scene = WriteTestScene(dir);
  auto chosen = RenderLocally(scene, kWidth, kHeight, 2, 3, kLightSamples, kSeed);
  auto other_seed = RenderLocally(scene, kWidth, kHeight, 2, 3, kLightSamples, kSeed + 1);
  auto own_samples = RenderLocally(scene, kWidth, kHeight, 2, 3, 0, kSeed);
  ASSERT_TRUE(chosen.ok() && other_seed.ok() && own_samples.ok());
  EXPECT_NE(CompareBits(*chosen, *other_seed), "") << "the seed changes nothing";
  EXPECT_NE(CompareBits(*chosen, *own_samples), "") << "light_samples changes nothing";
  fs::remove_all(dir);
}

// Job ray counts are the sum of the accepted tiles' counts: they equal the core's counts for
// the whole frame, field by field, including samples clamped for overflowing radiance.
TEST(RenderService, JobRayCountsEqualTheCoreRender) {
  Cluster cluster;
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2)) << cluster.Logs();
  const fs::path dir = cluster.dir() / "scene";
  WriteTestScene(dir);
  // The test scene plus a lamp whose intensity / d^2 overflows float: some samples clamp.
  std::string text;
  {
    std::ifstream in(dir / "scene.json");
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const std::string lights = "\"lights\": [";
  ASSERT_NE(text.find(lights), std::string::npos);
  text.insert(text.find(lights) + lights.size(),
              R"({"type": "point", "position": [0, 2, 1], "intensity": 3e38}, )");
  const fs::path scene = dir / "overflow.json";
  std::ofstream(scene) << text;
  JobRequest request = Job(scene, kWidth, kHeight, 16, /*spp=*/2, /*depth=*/3);
  request.seed = kSeed;
  const std::string id = SubmitOrDie(cluster, request);
  auto done = cluster.WaitForJob(id);
  ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
  ASSERT_EQ(done->state(), v1::JOB_STATE_COMPLETED) << done->error() << cluster.Logs();
  RenderStats local;
  ASSERT_TRUE(RenderLocally(scene, kWidth, kHeight, 2, 3, 0, kSeed, &local).ok());
  EXPECT_GT(local.shadow_rays, 0u);
  EXPECT_GT(local.secondary_rays, 0u);
  EXPECT_GT(local.clamped_samples, 0u);
  EXPECT_EQ(done->rays().primary_rays(), local.primary_rays);
  EXPECT_EQ(done->rays().shadow_rays(), local.shadow_rays);
  EXPECT_EQ(done->rays().secondary_rays(), local.secondary_rays);
  EXPECT_EQ(done->rays().clamped_samples(), local.clamped_samples);
  ExpectSameAsLocal(cluster, id, scene);
}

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

// Without speculative duplicates only requeueing can finish the tiles the lost workers held.
TEST(RenderService, SigkillAndSigstopMidJobStillCompleteWithSameBits) {
  Cluster cluster({"--heartbeat-timeout", ScaledSeconds(1), "--no-duplicates"});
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
  // First the broken stream alone: its tiles are requeued (and counted) as soon as it closes.
  cluster.worker(0).Signal(SIGKILL);
  ASSERT_TRUE(WaitFor([&] { return cluster.Stats().workers_lost() == 1; }, absl::Seconds(10)))
      << cluster.Logs();
  EXPECT_GT(cluster.Stats().tiles_requeued(), 0) << "the killed worker's tiles were not requeued";
  // Then a silent one, found by its missed heartbeat.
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
  const v1::CoordinatorStats stats = cluster.Stats();
  EXPECT_GT(stats.tiles_requeued(), 0) << stats.DebugString();
  EXPECT_EQ(stats.duplicates_dispatched(), 0) << stats.DebugString();
  cluster.worker(1).Signal(SIGCONT);
}

TEST(RenderService, WorkerStartedMidJobReceivesTiles) {
  // The first worker is held still (SIGSTOP, well within the heartbeat timeout) while the late
  // one starts, so tiles are certainly still queued when it registers, however slowly it starts
  // on a loaded machine.
  Cluster cluster({"--heartbeat-timeout", "30"});
  const int first = cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  const std::string id = SubmitOrDie(cluster, Job(scene, 128, 96, 8, 16));
  ASSERT_TRUE(cluster.WaitForFirstTile(id));
  cluster.worker(first).Signal(SIGSTOP);
  cluster.AddWorker(1);
  const bool registered = cluster.WaitForWorkers(2, absl::Seconds(20));
  cluster.worker(first).Signal(SIGCONT);
  ASSERT_TRUE(registered) << cluster.Logs();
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
  // Same size, the low-priority job submitted first: only the priority can put the other ahead.
  // 768 tiles each: far more than the worker's window (up to ~80 of these sub-millisecond
  // tiles) plus what it renders while the test polls, so the check below has a clear margin.
  JobRequest low = Job(scene, 256, 192, 8, 8);
  low.priority = 0;
  JobRequest high = low;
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
  // One worker, one thread: tiles are rendered strictly in dispatch order.
  cluster.AddWorker(1);
  auto high_done = cluster.WaitForJob(high_id, absl::Seconds(90));
  // Read at once: the low-priority job has had at most a window of tiles so far.
  auto low_when_high_done = cluster.GetJob(low_id);
  ASSERT_TRUE(high_done.ok() && low_when_high_done.ok()) << cluster.Logs();
  EXPECT_EQ(high_done->state(), v1::JOB_STATE_COMPLETED);
  EXPECT_LT(low_when_high_done->tiles_done(), low_when_high_done->tiles_total() / 4)
      << "the low-priority job got tiles before the high-priority one was done";
  auto low_done = cluster.WaitForJob(low_id, absl::Seconds(90));
  ASSERT_TRUE(low_done.ok()) << cluster.Logs();
  EXPECT_EQ(low_done->state(), v1::JOB_STATE_COMPLETED);
  EXPECT_LE(wire::FromProto(high_done->start_time()), wire::FromProto(low_done->start_time()));
  EXPECT_LT(wire::FromProto(high_done->end_time()), wire::FromProto(low_done->end_time()));
  ExpectSameAsLocal(cluster, high_id, scene);
  ExpectSameAsLocal(cluster, low_id, scene);
}

TEST(RenderService, CancelStopsWorkOnWorkers) {
  // Fast heartbeats bring the workers' counters in quickly (stretched under TSAN, where a
  // CPU-starved worker once missed 1 s of them and was dropped mid-test); no duplicates, so every
  // dispatched tile went to exactly one worker and must end there as rendered or cancelled.
  Cluster cluster({"--heartbeat-timeout", ScaledSeconds(1), "--no-duplicates"});
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  // 300 slow tiles: tens of seconds of work for two one-thread workers.
  const std::string id = SubmitOrDie(cluster, Job(scene, 320, 240, 16, 64));
  ASSERT_TRUE(cluster.WaitForFirstTile(id));
  auto cancelled = client::Cancel(Call(cluster), id);
  ASSERT_TRUE(cancelled.ok()) << cancelled.status();
  EXPECT_EQ(cancelled->state, "CANCELLED");
  // Every tile ever dispatched is accounted for by the workers: rendered or dropped. A worker
  // that ignored the cancel would still be rendering its queue, and drop nothing.
  v1::WorkerCounters totals;
  v1::CoordinatorStats stats;
  ASSERT_TRUE(WaitFor(
      [&] {
        stats = cluster.Stats();
        totals = cluster.WorkerTotals();
        return totals.tiles_cancelled() > 0 &&
               totals.tiles_rendered() + totals.tiles_cancelled() == stats.tiles_dispatched();
      },
      absl::Seconds(10)))
      << "rendered " << totals.tiles_rendered() << " + cancelled " << totals.tiles_cancelled()
      << " != dispatched " << stats.tiles_dispatched() << "\n"
      << cluster.Logs();
  auto st = cluster.GetJob(id);
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->state(), v1::JOB_STATE_CANCELLED);
  EXPECT_LT(totals.tiles_rendered(), st->tiles_total() / 4) << "the workers kept rendering";
  // Nothing of the cancelled job is left anywhere: a small job afterwards adds exactly its own
  // tiles to the rendered count.
  const std::string next = SubmitOrDie(cluster, Job(scene, 32, 32, 16, 1));
  auto next_done = cluster.WaitForJob(next);
  ASSERT_TRUE(next_done.ok()) << next_done.status();
  EXPECT_EQ(next_done->state(), v1::JOB_STATE_COMPLETED);
  v1::WorkerCounters after;
  EXPECT_TRUE(WaitFor(
      [&] {
        after = cluster.WorkerTotals();
        return after.tiles_rendered() >= totals.tiles_rendered() + next_done->tiles_total();
      },
      absl::Seconds(10)));
  EXPECT_EQ(after.tiles_rendered(), totals.tiles_rendered() + next_done->tiles_total());
  EXPECT_EQ(after.tiles_cancelled(), totals.tiles_cancelled());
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
  auto first_done = cluster.WaitForJob(first->job_id);
  ASSERT_TRUE(first_done.ok()) << first_done.status();
  // Heartbeats carry the counters; wait until both workers reported their first job's tiles.
  v1::WorkerCounters cold;
  ASSERT_TRUE(WaitFor(
      [&] {
        cold = cluster.WorkerTotals();
        return cold.tiles_rendered() >= first_done->tiles_total() && cold.scene_builds() == 2;
      },
      absl::Seconds(10)))
      << cold.DebugString();
  const v1::CoordinatorStats cold_stats = cluster.Stats();
  // The cold run moved the files: uploaded once, each worker fetched the scene and its mesh.
  EXPECT_EQ(cold_stats.files_uploaded(), first->upload.files_uploaded);
  EXPECT_GE(cold.files_fetched(), 2 * first->upload.files);
  EXPECT_GT(cold.bytes_fetched(), 0);
  EXPECT_EQ(cold_stats.files_served(), cold.files_fetched());

  auto second = client::Submit(Call(cluster), Job(scene, 64, 48, 16, 2));
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(second->upload.files_uploaded, 0);
  auto second_done = cluster.WaitForJob(second->job_id);
  ASSERT_TRUE(second_done.ok()) << second_done.status();
  v1::WorkerCounters warm;
  ASSERT_TRUE(WaitFor(
      [&] {
        warm = cluster.WorkerTotals();
        return warm.tiles_rendered() >= cold.tiles_rendered() + second_done->tiles_total();
      },
      absl::Seconds(10)));
  const v1::CoordinatorStats warm_stats = cluster.Stats();
  EXPECT_EQ(warm_stats.files_uploaded(), cold_stats.files_uploaded());
  EXPECT_EQ(warm_stats.bytes_uploaded(), cold_stats.bytes_uploaded());
  EXPECT_EQ(warm_stats.files_served(), cold_stats.files_served());
  EXPECT_EQ(warm.files_fetched(), cold.files_fetched()) << "the second job transferred files";
  EXPECT_EQ(warm.bytes_fetched(), cold.bytes_fetched());
  EXPECT_EQ(warm.scene_builds(), cold.scene_builds()) << "the second job rebuilt a BVH";
  // Every tile of the second job was rendered on a scene already in a worker's cache.
  EXPECT_GE(warm.scene_cache_hits() - cold.scene_cache_hits(), second_done->tiles_total());
  // And each worker says which scene it holds (the dashboard's workers page shows it).
  absl::StatusOr<v1::ListWorkersResponse> workers = cluster.ListWorkers();
  ASSERT_TRUE(workers.ok()) << workers.status();
  ASSERT_EQ(workers->workers_size(), 2);
  for (const v1::WorkerStatus& w : workers->workers()) {
    ASSERT_EQ(w.cached_scenes_size(), 1) << w.ShortDebugString();
    EXPECT_EQ(w.cached_scenes(0), "mesh_scene.json@" + second_done->bundle_digest().substr(0, 12));
  }
  ExpectSameAsLocal(cluster, second->job_id, scene);
}

// --tile-costs (on by default): the second `auto` job of a scene with one costly spot (glass
// spheres in a corner) is cut by the first one's measured costs, and still has the local
// render's bits.
TEST(RenderService, AnAutoJobRenderedAgainIsCutByItsCostsWithTheSameBits) {
  Cluster cluster;
  cluster.AddWorker(1);
  cluster.AddWorker(1);
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  const fs::path scene = SourceDir() / "bench" / "loadtest" / "scenes" / "uneven.json";
  // auto on 2 threads: 32 px, 6 x 4 tiles.
  auto first = client::Submit(Call(cluster), Job(scene, 192, 108, 0, 2));
  ASSERT_TRUE(first.ok()) << first.status();
  auto first_done = cluster.WaitForJob(first->job_id);
  ASSERT_TRUE(first_done.ok()) << first_done.status() << cluster.Logs();
  EXPECT_EQ(first_done->tile_size(), 32);
  EXPECT_EQ(first_done->tiles_total(), 24);
  ExpectSameAsLocal(cluster, first->job_id, scene);

  auto second = client::Submit(Call(cluster), Job(scene, 192, 108, 0, 2));
  ASSERT_TRUE(second.ok()) << second.status();
  auto second_done = cluster.WaitForJob(second->job_id);
  ASSERT_TRUE(second_done.ok()) << second_done.status() << cluster.Logs();
  EXPECT_EQ(second_done->tile_size(), 32);
  EXPECT_GT(second_done->tiles_total(), 24) << "the costly tiles were not cut";
  ExpectSameAsLocal(cluster, second->job_id, scene);
}

// A draining worker hands its queued tiles back at once; the other worker renders them long
// before the heartbeat timeout or the tile lease could have requeued them.
TEST(RenderService, WorkerDrainsOnSigterm) {
  Cluster cluster({"--heartbeat-timeout", "60", "--tile-lease", "60"});
  cluster.AddWorker(1, {"--name", "drainer"});
  cluster.AddWorker(1, {"--name", "stayer"});
  ASSERT_TRUE(cluster.WaitForWorkers(2));
  const fs::path scene = SourceDir() / "scenes" / "cornell_box.json";
  // Tiles of a few milliseconds: once the scheduler has measured the drainer's rate it keeps
  // about 50 ms of tiles queued there (threads + rate * 50 ms). Much faster tiles would not do:
  // the worker would finish each batch before the next assignment arrives, queue empty.
  const std::string id = SubmitOrDie(cluster, Job(scene, 128, 96, 8, 64));
  // Holding three tiles or more, having delivered some (so the window is the measured one), a
  // one-thread worker usually has tiles waiting in its queue. On a loaded machine it may have
  // rendered them all (or hold only results lingering for their batch) by the time SIGTERM
  // lands, so what is checked is what its own drain log line says it held: every queued tile
  // came back at once, and the other worker rendered it long before the 60 s heartbeat timeout
  // or tile lease could have requeued it.
  ASSERT_TRUE(WaitFor(
      [&] {
        auto w = cluster.FindWorker("drainer");
        return w && w->tiles_credited() >= 5 && w->tiles_in_flight() >= 3;
      },
      absl::Seconds(30)))
      << cluster.Logs();
  const absl::Time sigterm = absl::Now();
  cluster.worker(0).Signal(SIGTERM);
  EXPECT_EQ(cluster.worker(0).Wait(absl::Seconds(30)), 0) << cluster.Logs();
  auto done = cluster.WaitForJob(id, absl::Seconds(30));
  ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
  EXPECT_LT(absl::Now() - sigterm, absl::Seconds(30));
  ExpectSameAsLocal(cluster, id, scene);
  const std::string log = cluster.worker(0).log_text();
  const size_t at = log.find("event=worker_draining queued=");
  ASSERT_NE(at, std::string::npos) << log;
  const int queued = std::atoi(log.c_str() + at + std::strlen("event=worker_draining queued="));
  const v1::CoordinatorStats stats = cluster.Stats();
  // Assignments still in transit when it drained come back too, so at least the queued ones.
  EXPECT_GE(stats.tiles_returned(), queued) << stats.DebugString();
  if (queued == 0) std::cerr << "note: the drainer held no queued tile at SIGTERM this run\n";
  EXPECT_EQ(stats.workers_lost(), 0) << stats.DebugString();
}

TEST(RenderService, WatchStreamsProgressAndPreviewTiles) {
  Cluster cluster;
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const std::string id = SubmitOrDie(cluster, Job(scene, 64, 48, 8));
  grpc::ClientContext context;
  auto reader = WatchWithTiles(cluster, id, &context);
  // A second watcher that did not ask for previews gets progress only.
  grpc::ClientContext plain_context;
  plain_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::WatchJobRequest plain_request;
  plain_request.set_job_id(id);
  auto plain = cluster.stub().WatchJob(&plain_context, plain_request);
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
  int plain_tiles = 0;
  v1::JobStatus plain_last;
  for (int n = 0; plain->Read(&message) && n < 100000; ++n) {
    plain_tiles += message.tiles_size();
    plain_last = message.status();
  }
  ASSERT_TRUE(plain->Finish().ok());
  EXPECT_EQ(plain_last.state(), v1::JOB_STATE_COMPLETED);
  EXPECT_EQ(plain_tiles, 0) << "previews sent to a watcher that did not ask for them";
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
  ASSERT_EQ(RunCli({"submit", scene.string(), "--coordinator", cluster.address(),
                    "--insecure-plaintext", "-o", out.string(), "--tile", "16"},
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
      RunCli({"status", "job-424242", "--coordinator", cluster.address(), "--insecure-plaintext"},
             cluster.dir() / "c.log"),
      0);
  EXPECT_EQ(RunCli({"--help"}, cluster.dir() / "e.log"), 0);
}

// The CLI checks a scene without importing its meshes (docs/scene-format.md, "Where scenes are
// checked"): a mesh file that exists but cannot be read reaches the worker, whose message fails
// the job and is what the user reads; a missing one is still refused before any upload.
TEST(Cli, AMeshFileThatCannotBeReadFailsTheJobWithTheWorkersMessage) {
  const fs::path dir = fs::path(::testing::TempDir()) / absl::StrCat("tilecast-broken-", getpid());
  fs::create_directories(dir);
  std::ofstream(dir / "broken.obj") << "this is not an OBJ file\n";
  std::ofstream(dir / "scene.json")
      << R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]}, "image": {"width": 32, )"
      << R"("height": 24}, "materials": {"white": {"diffuse": 0.8}}, )"
      << R"("objects": [{"type": "mesh", "file": "broken.obj", "material": "white"}]})";
  const auto read_log = [](const fs::path& log) {
    std::ifstream in(log);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  EXPECT_EQ(RunCli({"render", (dir / "scene.json").string(), "-o", (dir / "out.png").string(),
                    "--threads", "1"},
                   dir / "broken.log"),
            1);
  const std::string broken = read_log(dir / "broken.log");
  EXPECT_NE(broken.find("FAILED: worker w-1: mesh \"broken.obj\": cannot be read: "),
            std::string::npos)
      << broken;
  EXPECT_FALSE(fs::exists(dir / "out.png"));

  fs::remove(dir / "broken.obj");
  EXPECT_EQ(RunCli({"render", (dir / "scene.json").string(), "-o", (dir / "out.png").string()},
                   dir / "missing.log"),
            1);
  const std::string missing = read_log(dir / "missing.log");
  EXPECT_NE(missing.find("mesh \"broken.obj\": file not found"), std::string::npos) << missing;
  EXPECT_EQ(missing.find("job-"), std::string::npos) << "no job was submitted: " << missing;
  fs::remove_all(dir);
}

// `tilecast workers`: one line per worker and the coordinator's stats line of
// docs/operations.md, with the counts of what this cluster did.
TEST(Cli, WorkersPrintsEachWorkerAndTheCoordinatorStats) {
  Cluster cluster;
  cluster.AddWorker(2, {"--name", "cli-worker"});
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  const fs::path out = cluster.dir() / "out.exr";
  std::string printed;
  ASSERT_EQ(
      cluster.RunCli({"submit", scene.string(), "-o", out.string(), "--tile", "16"}, &printed), 0)
      << printed;
  // 64x48 in 16-pixel tiles: 12 tiles, all rendered by the one worker (heartbeat permitting).
  ASSERT_TRUE(WaitFor(
      [&] {
        auto w = cluster.FindWorker("cli-worker");
        return w && w->counters().tiles_rendered() == 12;
      },
      absl::Seconds(10)));
  ASSERT_EQ(cluster.RunCli({"workers"}, &printed), 0) << printed;
  EXPECT_NE(printed.find("w-1    ACTIVE   threads=2 in_flight=0"), std::string::npos) << printed;
  EXPECT_NE(printed.find(" rendered=12 scene_builds=1 "), std::string::npos) << printed;
  EXPECT_NE(printed.find(" name=cli-worker "), std::string::npos) << printed;
  EXPECT_NE(printed.find("coordinator: workers=1 jobs_submitted=1 files_uploaded=2 "),
            std::string::npos)
      << printed;
  EXPECT_NE(printed.find(" files_served=2 tiles_dispatched=12 duplicates=0 duplicate_results=0 "
                         "tiles_requeued=0 tiles_returned=0 workers_lost=0 draining=no\n"),
            std::string::npos)
      << printed;
}

// The coordinator logs its whole configuration once at start (operators read it to check
// flags and environment took effect).
TEST(Cli, CoordinatorStartedLogLineCarriesItsConfig) {
  Cluster cluster({"--default-tile", "24", "--max-queued-jobs", "5", "--no-duplicates",
                   "--heartbeat-timeout", "3", "--bad-tile-limit", "5", "--memory-budget-mb", "64",
                   "--retain-jobs", "9", "--retain-hours", "0.5", "--store-sync", "full"});
  std::string line;
  ASSERT_TRUE(WaitFor(
      [&] {
        const std::string log = cluster.coordinator().log_text();
        const size_t at = log.find("event=coordinator_started");
        if (at == std::string::npos) return false;
        line = log.substr(at, log.find('\n', at) - at);
        return true;
      },
      absl::Seconds(5)))
      << cluster.Logs();
  const std::string port = cluster.address().substr(cluster.address().rfind(':') + 1);
  EXPECT_NE(line.find(absl::StrCat("port=", port,
                                   " listen=127.0.0.1:0 worker_listen=shared tls=off "
                                   "worker_ca=none auth=off data_dir=")),
            std::string::npos)
      << line;
  EXPECT_NE(line.find(" default_tile=24 "), std::string::npos) << line;
  EXPECT_NE(line.find(" max_queued_jobs=5 memory_budget_bytes=67108864 retain_jobs=9 "
                      "retain_age=30m store_sync=full heartbeat_timeout=3s tile_lease=2m "),
            std::string::npos)
      << line;
  EXPECT_NE(line.find(" duplicates=off bad_tile_limit=5 keepalive="), std::string::npos) << line;
}

TEST(Cli, QualityPresetSetsTheKnobsItWasNotGiven) {
  const fs::path dir = fs::path(::testing::TempDir()) / absl::StrCat("tilecast-quality-", getpid());
  fs::create_directories(dir);
  const fs::path scene = WriteTestScene(dir / "scene");
  // draft = spp 1, max_depth 2, light_samples 1, min_ray_weight 1/64
  // (common/types/quality_presets.cpp); --spp overrides its spp.
  const fs::path out = dir / "draft.exr";
  ASSERT_EQ(RunCli({"render", scene.string(), "-o", out.string(), "--quality", "draft", "--spp",
                    "2", "--threads", "2"},
                   dir / "draft.log"),
            0);
  auto image = ReadImage(out);
  ASSERT_TRUE(image.ok()) << image.status();
  RenderSettings draft;
  draft.width = 64;
  draft.height = 48;
  draft.spp = 2;
  draft.max_depth = 2;
  draft.light_samples = 1;
  draft.min_ray_weight = 1.0f / 64;
  auto local = RenderLocally(scene, draft);
  ASSERT_TRUE(local.ok());
  EXPECT_EQ(CompareBits(*local, *image), "");

  // --min-ray-weight wins over the preset's. The scene's mirror reflects 0.8, so 0.9 cuts its
  // reflection, which the draft's 1/64 keeps.
  const fs::path cut = dir / "cut.exr";
  ASSERT_EQ(RunCli({"render", scene.string(), "-o", cut.string(), "--quality", "draft", "--spp",
                    "2", "--min-ray-weight", "0.9", "--threads", "2"},
                   dir / "cut.log"),
            0);
  auto cut_image = ReadImage(cut);
  ASSERT_TRUE(cut_image.ok()) << cut_image.status();
  draft.min_ray_weight = 0.9f;
  auto cut_local = RenderLocally(scene, draft);
  ASSERT_TRUE(cut_local.ok());
  EXPECT_EQ(CompareBits(*cut_local, *cut_image), "");
  EXPECT_NE(CompareBits(*cut_local, *image), "") << "--min-ray-weight 0.9 changed nothing";
  EXPECT_EQ(
      RunCli({"render", scene.string(), "-o", (dir / "y.exr").string(), "--min-ray-weight", "1.5"},
             dir / "heavy.log"),
      105);
  std::ifstream heavy_log(dir / "heavy.log");
  const std::string heavy((std::istreambuf_iterator<char>(heavy_log)),
                          std::istreambuf_iterator<char>());
  EXPECT_NE(heavy.find("--min-ray-weight"), std::string::npos) << heavy;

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

// The pixel filter travels end to end: from the flags (submit) or the scene's render.filter,
// flags overriding the scene (render, the embedded farm), always the core's bits for that
// filter, and never the box's.
TEST(Cli, PixelFilterFromTheSceneOrTheFlagsGivesTheCoreBits) {
  Cluster cluster;
  cluster.AddWorker(2);
  ASSERT_TRUE(cluster.WaitForWorkers(1));
  const fs::path dir = cluster.dir() / "scene";
  const fs::path scene = WriteTestScene(dir);
  std::string text;
  {
    std::ifstream in(scene);
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const std::string render = R"("render": {"spp": 2, "max_depth": 3})";
  ASSERT_NE(text.find(render), std::string::npos);
  text.replace(text.find(render), render.size(),
               R"("render": {"spp": 2, "max_depth": 3, )"
               R"("filter": {"type": "gaussian", "radius": 1.25, "sigma": 0.4}})");
  const fs::path gaussian_scene = dir / "gaussian.json";
  std::ofstream(gaussian_scene) << text;

  // Small and ragged (8-pixel tiles), so that the filter's reach across tile edges shows.
  RenderSettings settings;
  settings.width = 21;
  settings.height = 13;
  settings.spp = 2;
  settings.max_depth = 3;
  const std::vector<std::string> small = {"--size", "21x13", "--tile", "8"};
  auto box = RenderLocally(scene, settings);
  ASSERT_TRUE(box.ok()) << box.status();
  const auto render_and_compare = [&](const std::string& name, const fs::path& scene_file,
                                      std::vector<std::string> args, const PixelFilter& filter) {
    SCOPED_TRACE(name);
    const fs::path out = cluster.dir() / (name + ".exr");
    args.insert(args.begin() + 1, {scene_file.string(), "-o", out.string()});
    args.insert(args.end(), small.begin(), small.end());
    std::string printed;
    ASSERT_EQ(args[0] == "submit" ? cluster.RunCli(args, &printed)
                                  : RunCli(args, cluster.dir() / (name + ".log")),
              0)
        << printed;
    auto image = ReadImage(out);
    ASSERT_TRUE(image.ok()) << image.status();
    RenderSettings with_filter = settings;
    with_filter.filter = filter;
    auto local = RenderLocally(scene_file, with_filter);
    ASSERT_TRUE(local.ok()) << local.status();
    EXPECT_EQ(CompareBits(*local, *image), "");
    EXPECT_NE(CompareBits(*box, *image), "") << "the filter changed nothing";
  };
  PixelFilter catmull_rom{.type = PixelFilterType::kMitchell, .b = 0.0, .c = 0.5};
  render_and_compare("flags", scene,
                     {"submit", "--filter", "mitchell", "--filter-b", "0", "--filter-c", "0.5"},
                     catmull_rom);
  const PixelFilter scene_filter{.type = PixelFilterType::kGaussian, .radius = 1.25, .sigma = 0.4};
  render_and_compare("scene", gaussian_scene, {"submit"}, scene_filter);
  // --filter replaces the scene's filter whole (its sigma does not carry over to the tent);
  // --filter-radius alone keeps the scene's type and sigma.
  render_and_compare("override", gaussian_scene, {"render", "--threads", "2", "--filter", "tent"},
                     PixelFilter{.type = PixelFilterType::kTent});
  PixelFilter wider = scene_filter;
  wider.radius = 2.0;
  render_and_compare("radius", gaussian_scene, {"render", "--threads", "2", "--filter-radius", "2"},
                     wider);

  // Through the client library: the job reports the filter, and the worker rendered with it.
  JobRequest request = Job(scene, 21, 13, 8);
  request.filter = PixelFilterType::kLanczos;
  const std::string id = SubmitOrDie(cluster, request);
  auto done = cluster.WaitForJob(id);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->settings().filter().type(), v1::PIXEL_FILTER_TYPE_LANCZOS);
  ExpectSameAsLocal(cluster, id, scene);

  // A bad name is CLI11's validation error naming the flag and the valid names; a parameter of
  // another type fails before anything is uploaded.
  const fs::path bad_log = cluster.dir() / "bad.log";
  EXPECT_EQ(RunCli({"render", scene.string(), "--filter", "sinc"}, bad_log), 105);
  std::ifstream log(bad_log);
  const std::string bad((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(bad.find("--filter"), std::string::npos) << bad;
  EXPECT_NE(bad.find("unknown filter \"sinc\"; valid filters are box, tent, gaussian, mitchell, "
                     "lanczos"),
            std::string::npos)
      << bad;
  std::string printed;
  EXPECT_NE(cluster.RunCli({"submit", scene.string(), "--filter-sigma", "1"}, &printed), 0);
  EXPECT_NE(printed.find("--filter-sigma: only for the gaussian filter; the filter is box (the "
                         "scene's render.filter)"),
            std::string::npos)
      << printed;
  EXPECT_NE(cluster.RunCli({"submit", gaussian_scene.string(), "--filter-radius", "9"}, &printed),
            0);
  EXPECT_NE(printed.find("--filter-radius: must be 0 (the type's default) or in (0, 8] pixels"),
            std::string::npos)
      << printed;
}

}  // namespace
}  // namespace tilecast::testing
