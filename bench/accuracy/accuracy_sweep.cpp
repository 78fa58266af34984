// The speed/accuracy trade of one scene, measured. Renders a converged reference, then varies
// one knob at a time from a base setting (samples per pixel, maximum depth, area-light
// samples, BVH build quality, ROBUST, COMPACT, the precision of tiles on the wire), plus the
// quality presets and an optional grid over the three render knobs, and writes one CSV row per
// setting: median wall time of --runs renders and the error against the reference.
//
// Tile precision rows render the base setting, then pass every 16x16 tile through
// EncodeTilePixels/DecodeTilePixels as worker and coordinator do; their time adds the measured
// encode + decode time (column codec_s) but not the transfer over a real network, which depends
// on the link (the bytes per tile are printed and written to the CSV's first line).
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
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/types/quality_presets.h"
#include "common/types/tile_codec.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/image/texture_images.h"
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

// A ray-weight cut-off as the CSV names it: 0, or 1/N for the reciprocals the sweep uses.
std::string WeightName(float w) {
  if (w == 0.0f) return "0";
  return "1/" + std::to_string(int(std::lround(1.0 / double(w))));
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
  std::optional<TilePrecision> tile_precision;        // Set: tiles go through the wire codec.
  std::optional<TextureFiltering> texture_filtering;  // Set: overrides the scene's.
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
  double render_s = 0.0;  // Includes codec_s.
  double codec_s = 0.0;   // Encode + decode of every tile; 0 without a tile precision.
  uint64_t rays = 0;
  Image image;
};

constexpr int kTileSize = 16;  // Of the sweep's renders and of the codec's tiles.

// Sends `image` tile by tile through the wire codec, as worker (encode) and coordinator
// (decode) do, and returns the seconds spent in the codec alone: cutting the tiles out of and
// back into the image stands for work the service does not do (workers render into tile
// buffers), so it is not timed.
double ThroughWireCodec(Image& image, TilePrecision precision) {
  double seconds = 0.0;
  std::vector<float> tile, decoded;
  for (const TileRect& rect : SplitIntoTiles(image.width, image.height, kTileSize, kTileSize)) {
    tile.clear();
    for (int y = rect.y0; y < rect.y1; ++y) {
      tile.insert(tile.end(), image.pixel(rect.x0, y), image.pixel(rect.x0, y) + rect.width() * 4);
    }
    decoded.resize(tile.size());
    const auto start = std::chrono::steady_clock::now();
    const std::string wire = EncodeTilePixels(tile, precision);
    const absl::Status status = DecodeTilePixels(wire, precision, decoded);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!status.ok()) {
      std::cerr << "decode failed: " << status << "\n";
      std::exit(1);
    }
    image.PasteTile(rect, decoded.data());
  }
  return seconds;
}

Measured Run(const SceneDesc& base_desc, const Setting& setting, int runs, int threads) {
  SceneDesc desc = base_desc;
  desc.accel = setting.accel;
  if (setting.texture_filtering) desc.defaults.texture_filtering = *setting.texture_filtering;
  std::vector<double> build_times, render_times, codec_times;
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
    options.tile_size = kTileSize;
    auto frame = RenderFrame(**scene, setting.render, options);
    if (!frame.ok()) {
      std::cerr << "render failed: " << frame.status() << "\n";
      std::exit(1);
    }
    const double codec =
        setting.tile_precision ? ThroughWireCodec(frame->image, *setting.tile_precision) : 0.0;
    if (i == 0) continue;
    build_times.push_back(build);
    render_times.push_back(frame->seconds + codec);
    codec_times.push_back(codec);
    out.rays = frame->stats.total_rays();
    out.image = std::move(frame->image);
  }
  out.build_s = Median(build_times);
  out.render_s = Median(render_times);
  out.codec_s = Median(codec_times);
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
  std::vector<std::string> only_knobs;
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
  app.add_option("--only", only_knobs, "Measure only these knobs (e.g. --only filter)");
  CLI11_PARSE(app, argc, argv);
  if (name.empty()) name = std::filesystem::path(scene_path).stem().string();

  auto loaded = LoadSceneFile(scene_path);
  if (!loaded.ok()) {
    std::cerr << loaded.status() << "\n";
    return 1;
  }
  if (absl::Status s = PrepareImageTextures(&*loaded); !s.ok()) {
    std::cerr << s << "\n";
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
  // Textures point sampled: at 256 spp that converges to the pixel's true average, which ray
  // cones only approximate (their rows then show that bias next to point sampling's noise).
  reference.texture_filtering = TextureFiltering::kPoint;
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
  // Adaptive tree depth: the ray-weight cut-off at the base depth and at depth 8 (where glass
  // spawns the most rays the cut can save), 1/255 being POV-Ray's adc_bailout default.
  for (int depth : {base_depth, 8}) {
    for (float w : {0.0f, 1.0f / 1024, 1.0f / 255, 1.0f / 64, 1.0f / 16}) {
      add("min_ray_weight", WeightName(w) + "/d" + std::to_string(depth), [=](Setting& s) {
        s.render.max_depth = depth;
        s.render.min_ray_weight = w;
      });
    }
  }
  for (BuildQuality q : {BuildQuality::kLow, BuildQuality::kMedium, BuildQuality::kHigh}) {
    add("build_quality", QualityName(q), [q](Setting& s) { s.accel.build_quality = q; });
  }
  add("robust", "1", [](Setting& s) { s.accel.robust = true; });
  for (TilePrecision p : {TilePrecision::kFloat32, TilePrecision::kFloat16}) {
    add("tile_precision", std::string(TilePrecisionName(p)),
        [p](Setting& s) { s.tile_precision = p; });
  }
  add("compact", "1", [](Setting& s) { s.accel.compact = true; });
  for (const QualityPreset& preset : QualityPresets()) {
    add("preset", std::string(preset.name),
        [&preset](Setting& s) { (void)ApplyQualityPreset(preset.name, &s.render); });
  }
  // Each preset with other cut-offs: where the presets' own value comes from.
  for (const QualityPreset& preset : QualityPresets()) {
    for (float w : {0.0f, 1.0f / 1024, 1.0f / 255, 1.0f / 64}) {
      add("preset_weight", std::string(preset.name) + "/" + WeightName(w),
          [&preset, w](Setting& s) {
            (void)ApplyQualityPreset(preset.name, &s.render);
            s.render.min_ray_weight = w;
          });
    }
  }
  // Pixel filters: each against a reference made with the same filter (a filter changes the
  // converged image, not only its noise), at the base spp and at 4x that.
  for (PixelFilterType type :
       {PixelFilterType::kBox, PixelFilterType::kTent, PixelFilterType::kGaussian,
        PixelFilterType::kMitchell, PixelFilterType::kLanczos}) {
    for (int spp : {base_spp, 4 * base_spp}) {
      add("filter", std::string(PixelFilterName(type)) + "/" + std::to_string(spp),
          [type, spp](Setting& s) {
            s.render.filter.type = type;
            s.render.spp = spp;
          });
    }
  }
  // Texture level of detail: ray cones against point sampling, each at 1 to 64 spp, against the
  // reference (whose 256 spp converge either way). Only scenes with textures differ.
  for (TextureFiltering mode : {TextureFiltering::kCone, TextureFiltering::kPoint}) {
    for (int spp : {1, 4, 16, 64}) {
      add("texture_filtering",
          std::string(mode == TextureFiltering::kCone ? "cone" : "point") + "/" +
              std::to_string(spp),
          [mode, spp](Setting& s) {
            s.texture_filtering = mode;
            s.render.spp = spp;
          });
    }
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

  // The codec's own error, apart from sampling noise: the base render through float16 tiles
  // against the same render through float32 tiles (bit-exact, the render itself).
  const Measured base_float32 = Run(desc, {"base", "", base, {}, TilePrecision::kFloat32}, 1, 1);
  const Measured base_float16 = Run(desc, {"base", "", base, {}, TilePrecision::kFloat16}, 1, 1);
  const Errors codec_error = Measure(base_float16.image, base_float32.image);
  double max_relative = 0.0;
  for (size_t i = 0; i < base_float32.image.rgba.size(); ++i) {
    const double exact = base_float32.image.rgba[i];
    if (exact >= std::ldexp(1.0, -14)) {  // binary16's normal range.
      max_relative = std::max(max_relative, std::abs(base_float16.image.rgba[i] - exact) / exact);
    }
  }
  const size_t tile_pixels = size_t(kTileSize) * kTileSize;
  char codec_line[512];
  std::snprintf(codec_line, sizeof(codec_line),
                "tile_precision: bytes per %dx%d tile float32=%zu float16=%zu; float16 vs float32 "
                "of the base render: rmse=%.3g relmse=%.3g max_rel=%.3g (2^-11=%.3g); time "
                "excludes network transfer",
                kTileSize, kTileSize, tile_pixels * TileBytesPerPixel(TilePrecision::kFloat32),
                tile_pixels * TileBytesPerPixel(TilePrecision::kFloat16), codec_error.rmse,
                codec_error.relmse, max_relative, std::ldexp(1.0, -11));
  std::cerr << name << ": " << codec_line << "\n";

  std::ofstream csv(out_path);
  csv << "# scene=" << name << " size=" << width << "x" << height << " runs=" << runs
      << " threads=" << threads << " reference=spp" << ref_spp << "/depth" << ref_depth << "/ls"
      << ref_light_samples
      << " robust high; psnr peak=1 on [0,1]-clamped linear; relmse eps=" << kRelMseEpsilon
      << "; reference noise floor rmse=" << floor.rmse << " relmse=" << floor.relmse << "; "
      << codec_line << "\n";
  csv << "scene,knob,value,spp,max_depth,light_samples,min_ray_weight,build_quality,robust,"
         "compact,width,height,runs,build_s,render_s,total_s,mrays_per_s,rays,rmse,psnr_db,relmse,"
         "codec_s\n";
  std::map<std::string, Image> filter_references;  // By filter name; the box's is `ref`.
  for (const Setting& s : settings) {
    if (!only_knobs.empty() &&
        std::find(only_knobs.begin(), only_knobs.end(), s.knob) == only_knobs.end()) {
      continue;
    }
    const Image* reference_image = &ref.image;
    if (!IsUnitBox(s.render.filter)) {
      const std::string filter_name(PixelFilterName(s.render.filter.type));
      auto found = filter_references.find(filter_name);
      if (found == filter_references.end()) {
        Setting filtered = reference;
        filtered.render.filter = s.render.filter;
        std::cerr << name << ": reference with the " << filter_name << " filter...\n";
        found = filter_references.emplace(filter_name, Run(desc, filtered, 1, threads).image).first;
      }
      reference_image = &found->second;
    }
    const Measured m = Run(desc, s, runs, threads);
    const Errors e = Measure(m.image, *reference_image);
    char line[512];
    std::snprintf(
        line, sizeof(line),
        "%s,%s,%s,%d,%d,%d,%.6g,%s,%d,%d,%d,%d,%d,%.6f,%.6f,%.6f,%.3f,%llu,%.6g,%.3f,%.6g,"
        "%.6f\n",
        name.c_str(), s.knob.c_str(), s.value.c_str(), s.render.spp, s.render.max_depth,
        s.render.light_samples, s.render.min_ray_weight, QualityName(s.accel.build_quality),
        s.accel.robust, s.accel.compact, width, height, runs, m.build_s, m.render_s,
        m.build_s + m.render_s, double(m.rays) / m.render_s * 1e-6, (unsigned long long)m.rays,
        e.rmse, e.psnr_db, e.relmse, m.codec_s);
    csv << line << std::flush;
    std::cerr << line;
  }
  return 0;
}
