// The speed/accuracy trade of one scene, measured. Renders a converged reference, then varies
// one knob at a time from a base setting (samples per pixel, maximum depth, area-light
// samples, BVH build quality, ROBUST, COMPACT), plus the quality presets and an optional grid
// over the three render knobs, and writes one CSV row per setting: median wall time of
// --runs renders and the error against the reference.
//
// Metrics (per channel, averaged over pixels and RGB, linear radiance):
//   rmse     sqrt(mean (x - y)^2), unclamped.
//   psnr_db  10 log10(1 / MSE) on values clamped to [0, 1], i.e. peak = 1.
//   relmse   mean (x - y)^2 / (y^2 + 0.01), epsilon 0.01, no firefly trimming.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include "worker/core/quality_presets.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/scene/scene_loader.h"

namespace tilecast {
namespace {

constexpr double kRelMseEpsilon = 0.01;

struct Errors {
  double rmse = 0.0;
  double psnr_db = 0.0;
  double relmse = 0.0;
};

Errors Measure(const Image& test, const Image& reference) {
  double sum_sq = 0.0, sum_sq_clamped = 0.0, sum_rel = 0.0;
  const size_t pixels = size_t(test.width) * size_t(test.height);
  for (size_t p = 0; p < pixels; ++p) {
    for (int c = 0; c < 3; ++c) {
      const double x = test.rgba[p * 4 + c], y = reference.rgba[p * 4 + c];
      const double d = x - y;
      sum_sq += d * d;
      const double dc = std::clamp(x, 0.0, 1.0) - std::clamp(y, 0.0, 1.0);
      sum_sq_clamped += dc * dc;
      sum_rel += d * d / (y * y + kRelMseEpsilon);
    }
  }
  const double n = double(pixels * 3);
  Errors e;
  e.rmse = std::sqrt(sum_sq / n);
  const double mse_clamped = sum_sq_clamped / n;
  e.psnr_db = mse_clamped > 0.0 ? 10.0 * std::log10(1.0 / mse_clamped) : 999.0;
  e.relmse = sum_rel / n;
  return e;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Setting {
  std::string knob;
  std::string value;
  RenderSettings render;
  AccelOptions accel;
};

const char* QualityName(BuildQuality q) {
  switch (q) {
    case BuildQuality::kLow:
      return "low";
    case BuildQuality::kMedium:
      return "medium";
    case BuildQuality::kHigh:
      return "high";
  }
  return "?";
}

struct Measured {
  double build_s = 0.0;
  double render_s = 0.0;
  uint64_t rays = 0;
  Image image;
};

Measured Run(const SceneDesc& base_desc, const Setting& setting, int runs, int threads) {
  SceneDesc desc = base_desc;
  desc.accel = setting.accel;
  std::vector<double> build_times, render_times;
  Measured out;
  // One untimed warm-up (page faults, Embree's lazy init), then `runs` timed repetitions.
  for (int i = 0; i <= runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    auto scene = BuildRenderScene(desc);
    const double build =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!scene.ok()) {
      std::cerr << "build failed: " << scene.status() << "\n";
      std::exit(1);
    }
    FrameOptions options;
    options.threads = threads;
    options.tile_size = 16;
    auto frame = RenderFrame(**scene, setting.render, options);
    if (!frame.ok()) {
      std::cerr << "render failed: " << frame.status() << "\n";
      std::exit(1);
    }
    if (i == 0) continue;
    build_times.push_back(build);
    render_times.push_back(frame->seconds);
    out.rays = frame->stats.total_rays();
    out.image = std::move(frame->image);
  }
  out.build_s = Median(build_times);
  out.render_s = Median(render_times);
  return out;
}

}  // namespace
}  // namespace tilecast

int main(int argc, char** argv) {
  using namespace tilecast;
  CLI::App app{"Speed/accuracy sweep of one scene: CSV of median time and error per setting"};
  std::string scene_path, name, out_path;
  int width = 160, height = 120, runs = 5, threads = 2;
  int ref_spp = 256, ref_depth = 12, ref_light_samples = 16;
  int base_spp = 4, base_depth = 5, base_light_samples = 4;
  bool grid = false;
  app.add_option("--scene", scene_path, "Scene JSON file")->required();
  app.add_option("--name", name, "Scene name in the CSV (default: file stem)");
  app.add_option("--out", out_path, "CSV output path")->required();
  app.add_option("--width", width);
  app.add_option("--height", height);
  app.add_option("--runs", runs, "Timed renders per setting (median reported)");
  app.add_option("--threads", threads, "Render threads");
  app.add_option("--ref-spp", ref_spp);
  app.add_option("--ref-depth", ref_depth);
  app.add_option("--ref-light-samples", ref_light_samples);
  app.add_option("--base-spp", base_spp);
  app.add_option("--base-depth", base_depth);
  app.add_option("--base-light-samples", base_light_samples);
  app.add_flag("--grid", grid, "Also sweep spp x max_depth x light_samples jointly");
  CLI11_PARSE(app, argc, argv);
  if (name.empty()) name = std::filesystem::path(scene_path).stem().string();

  auto loaded = LoadSceneFile(scene_path);
  if (!loaded.ok()) {
    std::cerr << loaded.status() << "\n";
    return 1;
  }
  const SceneDesc desc = *loaded;

  RenderSettings base;
  base.width = width;
  base.height = height;
  base.spp = base_spp;
  base.max_depth = base_depth;
  base.light_samples = base_light_samples;

  // Reference: ROBUST, HIGH quality, many samples, a different seed from the test renders so
  // that their noise is independent. A second reference with another seed measures its own
  // residual noise (reported as the error floor).
  Setting reference{"reference", "", base, {BuildQuality::kHigh, true, false}};
  reference.render.spp = ref_spp;
  reference.render.max_depth = ref_depth;
  reference.render.light_samples = ref_light_samples;
  reference.render.seed = 1000003;
  std::cerr << name << ": reference " << ref_spp << " spp...\n";
  const Measured ref = Run(desc, reference, 1, threads);
  Setting reference2 = reference;
  reference2.render.seed = 2000003;
  const Measured ref2 = Run(desc, reference2, 1, threads);
  const Errors floor = Measure(ref2.image, ref.image);

  std::vector<Setting> settings;
  const auto add = [&](const std::string& knob, const std::string& value,
                       const std::function<void(Setting&)>& edit) {
    Setting s{knob, value, base, {}};
    edit(s);
    settings.push_back(s);
  };
  for (int v : {1, 2, 4, 8, 16, 32, 64}) {
    add("spp", std::to_string(v), [v](Setting& s) { s.render.spp = v; });
  }
  for (int v : {0, 1, 2, 3, 5, 8}) {
    add("max_depth", std::to_string(v), [v](Setting& s) { s.render.max_depth = v; });
  }
  for (int v : {1, 4, 9, 16, 36}) {
    add("light_samples", std::to_string(v), [v](Setting& s) { s.render.light_samples = v; });
  }
  for (BuildQuality q : {BuildQuality::kLow, BuildQuality::kMedium, BuildQuality::kHigh}) {
    add("build_quality", QualityName(q), [q](Setting& s) { s.accel.build_quality = q; });
  }
  add("robust", "1", [](Setting& s) { s.accel.robust = true; });
  add("compact", "1", [](Setting& s) { s.accel.compact = true; });
  for (const QualityPreset& preset : QualityPresets()) {
    add("preset", std::string(preset.name),
        [&preset](Setting& s) { (void)ApplyQualityPreset(preset.name, &s.render); });
  }
  if (grid) {
    for (int spp : {1, 2, 4, 8, 16}) {
      for (int depth : {1, 2, 4, 8}) {
        for (int ls : {1, 4, 16}) {
          add("grid", std::to_string(spp) + "/" + std::to_string(depth) + "/" + std::to_string(ls),
              [=](Setting& s) {
                s.render.spp = spp;
                s.render.max_depth = depth;
                s.render.light_samples = ls;
              });
        }
      }
    }
  }

  std::ofstream csv(out_path);
  csv << "# scene=" << name << " size=" << width << "x" << height << " runs=" << runs
      << " threads=" << threads << " reference=spp" << ref_spp << "/depth" << ref_depth << "/ls"
      << ref_light_samples
      << " robust high; psnr peak=1 on [0,1]-clamped linear; relmse eps=" << kRelMseEpsilon
      << "; reference noise floor rmse=" << floor.rmse << " relmse=" << floor.relmse << "\n";
  csv << "scene,knob,value,spp,max_depth,light_samples,build_quality,robust,compact,width,height,"
         "runs,build_s,render_s,total_s,mrays_per_s,rmse,psnr_db,relmse\n";
  for (const Setting& s : settings) {
    const Measured m = Run(desc, s, runs, threads);
    const Errors e = Measure(m.image, ref.image);
    char line[512];
    std::snprintf(line, sizeof(line),
                  "%s,%s,%s,%d,%d,%d,%s,%d,%d,%d,%d,%d,%.6f,%.6f,%.6f,%.3f,%.6g,%.3f,%.6g\n",
                  name.c_str(), s.knob.c_str(), s.value.c_str(), s.render.spp, s.render.max_depth,
                  s.render.light_samples, QualityName(s.accel.build_quality), s.accel.robust,
                  s.accel.compact, width, height, runs, m.build_s, m.render_s,
                  m.build_s + m.render_s, double(m.rays) / m.render_s * 1e-6, e.rmse, e.psnr_db,
                  e.relmse);
    csv << line << std::flush;
    std::cerr << line;
  }
  return 0;
}
