// Primary- and shadow-ray throughput of the renderer core on one mesh, with the camera given the
// way Embree's viewer takes it (-vp/-vi/-vu/-fov), so both render the same view of the same
// model; or the render of a whole scene file as its own settings ask (--scene), to time changes
// to the core without the service. Prints one CSV line per timed run and a summary with medians.
#include <pmmintrin.h>
#include <sys/resource.h>
#include <xmmintrin.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "worker/core/camera.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/image/texture_images.h"
#include "worker/scene/scene_loader.h"

namespace {

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

int64_t PeakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return int64_t(usage.ru_maxrss) * 1024;
}

// Every camera ray as an occlusion query, on `threads` threads over interleaved rows. Counts
// the queries as primary rays.
absl::StatusOr<tilecast::FrameStats> TraceOcclusion(const tilecast::RenderScene& scene,
                                                    const tilecast::RenderSettings& settings,
                                                    int threads) {
  const tilecast::Camera camera(scene.camera(), settings.width, settings.height);
  const auto start = std::chrono::steady_clock::now();
  std::atomic<int64_t> occluded{0};
  const auto rows = [&](int first) {
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    int64_t count = 0;
    for (int y = first; y < settings.height; y += threads) {
      for (int x = 0; x < settings.width; ++x) {
        const tilecast::Ray ray = camera.ConstructRayThroughPixel(x + 0.5f, y + 0.5f);
        count += scene.accelerator().Occluded(ray, /*coherent=*/true);
      }
    }
    occluded += count;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(rows, t);
  rows(0);
  for (std::thread& t : pool) t.join();
  tilecast::FrameStats result;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.stats.primary_rays = uint64_t(settings.width) * uint64_t(settings.height);
  if (occluded.load() == 0) return absl::InternalError("no camera ray hit the model");
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tilecast core ray-throughput benchmark"};
  std::string mesh;
  std::string scene_file;
  float min_ray_weight = 0.0f;
  std::string raw_out;
  std::array<double, 3> eye{0, 0, 5}, look_at{0, 0, 0}, up{0, 1, 0};
  double fov = 37;
  int width = 1024, height = 1024, threads = 1, runs = 5, warmup = 1, tile = 16, spp = 1;
  bool shadows = false;
  bool lit = false;
  bool occlusion = false;
  std::string label;
  auto* mesh_option =
      app.add_option("--mesh", mesh, "Mesh file (OBJ, PLY, glTF)")->check(CLI::ExistingFile);
  auto* scene_option =
      app.add_option("--scene", scene_file,
                     "Scene JSON rendered as it is (its camera, lights, image size, spp and "
                     "depth; --width, --height, --spp, --threads, --runs, --warmup, --tile "
                     "and --min-ray-weight apply), instead of --mesh")
          ->check(CLI::ExistingFile)
          ->excludes(mesh_option);
  app.add_option("--min-ray-weight", min_ray_weight,
                 "With --scene: RenderSettings::min_ray_weight (0: every ray to the depth limit)")
      ->check(CLI::Range(0.0f, 1.0f))
      ->needs(scene_option);
  auto* spp_option =
      app.add_option("--spp", spp, "With --scene: samples per pixel instead of the scene's")
          ->check(CLI::Range(1, 65536))
          ->needs(scene_option);
  app.add_option("--raw-out", raw_out,
                 "Write the last frame's float RGBA pixels to this file (to compare two builds' "
                 "images bit for bit)");
  app.add_option("--vp", eye, "Camera position");
  app.add_option("--vi", look_at, "Camera look-at point");
  app.add_option("--vu", up, "Camera up vector");
  app.add_option("--fov", fov, "Vertical field of view in degrees");
  auto* width_option = app.add_option("--width", width)->check(CLI::Range(1, 65536));
  auto* height_option = app.add_option("--height", height)->check(CLI::Range(1, 65536));
  app.add_option("--threads", threads)->check(CLI::Range(1, 1024));
  app.add_option("--runs", runs, "Timed runs")->check(CLI::Range(1, 1000));
  app.add_option("--warmup", warmup, "Untimed runs first")->check(CLI::Range(0, 1000));
  app.add_option("--tile", tile, "Tile size in pixels")->check(CLI::Range(1, 65536));
  app.add_flag("--shadows", shadows,
               "Add a shadow-casting directional light: one shadow ray per lit primary hit");
  app.add_flag("--lit", lit,
               "Add a directional light that casts no shadows: every hit reconstructs its normal "
               "and is shaded by it, about what viewer_stream's eyelight shading does per hit")
      ->excludes("--shadows");
  app.add_flag("--occlusion", occlusion,
               "Trace every camera ray as an occlusion (shadow) query instead of rendering, like "
               "Embree viewer's occlusion shader: raw shadow-ray throughput");
  app.add_option("--label", label, "Name printed in the CSV");
  // A scene file has its own camera and lights: the mesh mode's would be ignored, so refuse them.
  for (const char* mesh_only : {"--vp", "--vi", "--vu", "--fov", "--shadows", "--lit"}) {
    scene_option->excludes(mesh_only);
  }
  CLI11_PARSE(app, argc, argv);
  if (mesh.empty() == scene_file.empty()) {
    std::cerr << "error: give --mesh or --scene\n";
    return 2;
  }

  // The scene: the mesh in one grey Lambert material, ambient light so unlit pixels are not
  // black, and optionally the light of Embree viewer's default shader (direction (-1,-1,-1)).
  nlohmann::json scene = {
      {"camera", {{"eye", eye}, {"look_at", look_at}, {"up", up}, {"vfov_deg", fov}}},
      {"image", {{"width", width}, {"height", height}}},
      {"ambient", {0.2, 0.2, 0.2}},
      {"materials", {{"grey", {{"diffuse", {0.8, 0.8, 0.8}}}}}},
      {"lights", nlohmann::json::array()},
      {"objects",
       {{{"type", "mesh"},
         {"file", std::filesystem::path(mesh).filename().string()},
         {"material", "grey"}}}}};
  if (shadows || lit) {
    scene["lights"].push_back({{"type", "directional"},
                               {"direction", {-1, -1, -1}},
                               {"intensity", 1.0},
                               {"casts_shadows", shadows}});
  }
  // Scenes read files inside their folder only: the mesh's folder is this scene's.
  auto desc =
      scene_file.empty()
          ? tilecast::ParseScene(
                scene.dump(), std::filesystem::absolute(std::filesystem::path(mesh)).parent_path())
          : tilecast::LoadSceneFile(scene_file);
  if (!desc.ok()) {
    std::cerr << "error: " << desc.status() << "\n";
    return 1;
  }
  // A scene with image textures (e.g. textured_crate.json) is rendered with them, converted as
  // a worker converts them; other scenes never load the image module.
  if (absl::Status textures = tilecast::PrepareImageTextures(&*desc); !textures.ok()) {
    std::cerr << "error: " << textures << "\n";
    return 1;
  }
  const int64_t rss_before_build = PeakRssBytes();
  auto render_scene = tilecast::BuildRenderScene(*desc);
  if (!render_scene.ok()) {
    std::cerr << "error: " << render_scene.status() << "\n";
    return 1;
  }
  tilecast::RenderSettings settings;
  settings.width = width;
  settings.height = height;
  settings.spp = 1;
  settings.max_depth = 0;
  if (!scene_file.empty()) {
    if (width_option->count() == 0) settings.width = desc->defaults.width;
    if (height_option->count() == 0) settings.height = desc->defaults.height;
    settings.spp = spp_option->count() > 0 ? spp : desc->defaults.spp;
    settings.max_depth = desc->defaults.max_depth;
    settings.filter = desc->defaults.filter;
    settings.min_ray_weight = min_ray_weight;
  }
  tilecast::FrameOptions options;
  options.threads = threads;
  options.tile_size = tile;

  std::printf("label,run,threads,seconds,primary_mrays_per_s,total_mrays_per_s\n");
  std::vector<double> primary_rates, total_rates, seconds;
  uint64_t shadow_rays = 0, secondary_rays = 0;
  // One frame buffer for every run, as viewer_stream keeps one (a new 16 B/pixel image per
  // frame would add its zeroing, a serial 2-3 ms at 1024x1024, to each).
  tilecast::Image image(settings.width, settings.height);
  for (int run = -warmup; run < runs; ++run) {
    auto frame = occlusion ? TraceOcclusion(**render_scene, settings, threads)
                           : tilecast::RenderFrameInto(**render_scene, settings, options, &image);
    if (!frame.ok()) {
      std::cerr << "error: " << frame.status() << "\n";
      return 1;
    }
    if (run < 0) continue;
    const double primary = double(frame->stats.primary_rays) / frame->seconds / 1e6;
    const double total = double(frame->stats.total_rays()) / frame->seconds / 1e6;
    seconds.push_back(frame->seconds);
    shadow_rays = frame->stats.shadow_rays;
    secondary_rays = frame->stats.secondary_rays;
    primary_rates.push_back(primary);
    total_rates.push_back(total);
    std::printf("%s,%d,%d,%.4f,%.3f,%.3f\n", label.c_str(), run, threads, frame->seconds, primary,
                total);
  }
  if (!raw_out.empty()) {
    std::FILE* file = std::fopen(raw_out.c_str(), "wb");
    if (file == nullptr ||
        std::fwrite(image.rgba.data(), sizeof(float), image.rgba.size(), file) !=
            image.rgba.size() ||
        std::fclose(file) != 0) {
      std::cerr << "error: cannot write " << raw_out << "\n";
      return 1;
    }
  }
  std::printf(
      "summary label=%s threads=%d triangles=%lld median_seconds=%.5f shadow_rays=%llu "
      "secondary_rays=%llu "
      "median_primary_mrays_per_s=%.3f "
      "median_total_mrays_per_s=%.3f per_thread_primary=%.3f bvh_bytes=%lld "
      "peak_rss_bytes=%lld rss_before_build_bytes=%lld\n",
      label.c_str(), threads, (long long)(*render_scene)->triangle_count(), Median(seconds),
      (unsigned long long)shadow_rays, (unsigned long long)secondary_rays, Median(primary_rates),
      Median(total_rates), Median(primary_rates) / threads, (long long)(*render_scene)->bvh_bytes(),
      (long long)PeakRssBytes(), (long long)rss_before_build);
  return 0;
}
