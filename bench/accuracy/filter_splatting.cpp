// Filter importance sampling (what the renderer does: worker/core/filter_sampler.h) against
// splatting, the other way to reconstruct with a wide pixel filter, on one scene and the
// filters with a radius past half a pixel. For each filter and samples per pixel:
//
//   error    RMSE and relMSE against a converged reference with the same filter (FIS at
//            --reference-spp; the two estimators converge to the same image, and the row
//            "splat_vs_fis_reference" says how close at that count).
//   cost     FIS: the render's wall time (1 thread, camera rays in packets, median of --runs).
//            Splatting: the same samples must be traced (box-filter render time, same packets)
//            plus adding each sample into every pixel within the radius (timed alone), and a
//            tile must also trace the samples of the border its neighbours' samples reach,
//            ceil(radius - 0.5) pixels wide, for tiles to stay independent and bit-identical:
//            (T + 2b)^2 / T^2 more samples for tiles of T pixels (columns border_16 .. 64).
//
// Splatting here traces single rays through RayCaster::GetColor at stratified positions of
// its own (one pixel each, jittered), which only changes where the samples fall, not what a
// sample costs; textures are point-sampled (no ray cones), so use an untextured scene.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "common/types/pixel_filter.h"
#include "worker/core/camera.h"
#include "worker/core/ray_caster.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/core/sampling.h"
#include "worker/scene/scene_loader.h"

namespace tilecast {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

struct Errors {
  double rmse = 0, relmse = 0;
};
Errors Compare(const Image& test, const Image& reference) {
  double sq = 0, rel = 0;
  const size_t n = size_t(test.width) * test.height;
  for (size_t p = 0; p < n; ++p) {
    for (int c = 0; c < 3; ++c) {
      const double d = double(test.rgba[p * 4 + c]) - reference.rgba[p * 4 + c];
      const double y = reference.rgba[p * 4 + c];
      sq += d * d;
      rel += d * d / (y * y + 0.01);
    }
  }
  return {std::sqrt(sq / (3.0 * n)), rel / (3.0 * n)};
}

Image RenderFis(const RenderScene& scene, const RenderSettings& settings, double* seconds) {
  FrameOptions options;
  options.tile_size = 32;
  options.threads = 1;
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<FrameResult> frame = RenderFrame(scene, settings, options);
  if (seconds != nullptr) *seconds = Seconds(start);
  if (!frame.ok()) {
    std::cerr << frame.status() << "\n";
    std::exit(1);
  }
  return std::move(frame->image);
}

struct Sample {
  float x, y;  // Image position in pixels.
  Rgb color;
};

// Every sample of the image: spp per pixel, stratified and jittered within the pixel.
std::vector<Sample> TraceSamples(const RenderScene& scene, const RenderSettings& settings) {
  RenderSettings box = settings;
  box.filter = PixelFilter{};
  RenderStats stats;
  const RayCaster caster(scene, box, &stats);
  const Camera camera(scene.camera(), settings.width, settings.height);
  const int cols = int(std::ceil(std::sqrt(double(settings.spp))));
  const int rows = (settings.spp + cols - 1) / cols;
  std::vector<Sample> samples;
  samples.reserve(size_t(settings.width) * settings.height * settings.spp);
  for (int y = 0; y < settings.height; ++y) {
    for (int x = 0; x < settings.width; ++x) {
      for (int s = 0; s < settings.spp; ++s) {
        SampleStream random(settings.seed ^ 0x5a5a5a5au, uint32_t(x), uint32_t(y), uint32_t(s));
        const float jx = (float(s % cols) + random.Next()) / float(cols);
        const float jy = (float(s / cols % rows) + random.Next()) / float(rows);
        const float px = float(x) + jx, py = float(y) + jy;
        const Rgb color = caster.GetColor(camera.ConstructRayThroughPixel(px, py), 0,
                                          /*coherent=*/false, random);
        samples.push_back({px, py, color});
      }
    }
  }
  return samples;
}

// Adds each sample into every pixel whose centre is within the filter's radius, weighted by
// the filter, and normalises by the weights (pbrt-v3's film).
Image Splat(const std::vector<Sample>& samples, const PixelFilter& filter, int width, int height,
            double* seconds) {
  const FilterProfile profile(filter);
  const double radius = profile.radius();
  std::vector<double> sums(size_t(width) * height * 3, 0.0), weights(size_t(width) * height, 0.0);
  const auto start = std::chrono::steady_clock::now();
  for (const Sample& sample : samples) {
    const int x0 = std::max(0, int(std::ceil(sample.x - 0.5 - radius)));
    const int x1 = std::min(width - 1, int(std::floor(sample.x - 0.5 + radius)));
    const int y0 = std::max(0, int(std::ceil(sample.y - 0.5 - radius)));
    const int y1 = std::min(height - 1, int(std::floor(sample.y - 0.5 + radius)));
    for (int y = y0; y <= y1; ++y) {
      const double wy = profile(y + 0.5 - sample.y);
      for (int x = x0; x <= x1; ++x) {
        const double w = wy * profile(x + 0.5 - sample.x);
        const size_t p = size_t(y) * width + x;
        for (int c = 0; c < 3; ++c) sums[p * 3 + c] += w * sample.color[c];
        weights[p] += w;
      }
    }
  }
  Image image(width, height);
  for (size_t p = 0; p < weights.size(); ++p) {
    for (int c = 0; c < 3; ++c) {
      image.rgba[p * 4 + c] = weights[p] != 0.0 ? float(sums[p * 3 + c] / weights[p]) : 0.0f;
    }
    image.rgba[p * 4 + 3] = 1.0f;
  }
  if (seconds != nullptr) *seconds = Seconds(start);
  return image;
}

double BorderFactor(double radius, int tile) {
  const int border = int(std::ceil(radius - 0.5));
  return double(tile + 2 * border) * (tile + 2 * border) / (double(tile) * tile);
}

}  // namespace
}  // namespace tilecast

int main(int argc, char** argv) {
  using namespace tilecast;
  CLI::App app{"Filter importance sampling against splatting: error and cost"};
  std::string scene_path, out_path = "filter_splatting.csv";
  int width = 320, height = 240, reference_spp = 256, runs = 3, max_depth = 5;
  std::vector<int> spps = {1, 4, 16};
  app.add_option("--scene", scene_path)->required();
  app.add_option("--width", width);
  app.add_option("--height", height);
  app.add_option("--max-depth", max_depth);
  app.add_option("--reference-spp", reference_spp);
  app.add_option("--spp", spps);
  app.add_option("--runs", runs);
  app.add_option("--out", out_path);
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<SceneDesc> desc = LoadSceneFile(scene_path);
  if (!desc.ok()) {
    std::cerr << desc.status() << "\n";
    return 1;
  }
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(*desc);
  if (!scene.ok()) {
    std::cerr << scene.status() << "\n";
    return 1;
  }
  std::ofstream csv(out_path);
  csv << "filter,radius,method,spp,seconds,trace_s,splat_s,rmse,relmse,border_16,border_32,"
         "border_64\n";
  std::vector<PixelFilter> filters(4);
  filters[0].type = PixelFilterType::kTent;
  filters[1].type = PixelFilterType::kGaussian;
  filters[2].type = PixelFilterType::kMitchell;
  filters[3].type = PixelFilterType::kLanczos;
  for (const PixelFilter& filter : filters) {
    const std::string name(PixelFilterName(filter.type));
    const double radius = EffectiveRadius(filter);
    RenderSettings settings;
    settings.width = width;
    settings.height = height;
    settings.max_depth = max_depth;
    settings.filter = filter;
    settings.spp = reference_spp;
    const Image reference = RenderFis(**scene, settings, nullptr);
    const std::vector<Sample> many = TraceSamples(**scene, settings);
    const Errors agreement = Compare(Splat(many, filter, width, height, nullptr), reference);
    const auto border = [&](int tile) { return BorderFactor(radius, tile); };
    csv << name << "," << radius << ",splat_vs_fis_reference," << reference_spp << ",,,,"
        << agreement.rmse << "," << agreement.relmse << "," << border(16) << "," << border(32)
        << "," << border(64) << "\n";
    for (int spp : spps) {
      settings.spp = spp;
      std::vector<double> fis_times, box_times, splat_times;
      Image fis, splat;
      for (int run = 0; run < runs; ++run) {
        double t = 0;
        fis = RenderFis(**scene, settings, &t);
        fis_times.push_back(t);
        RenderSettings box = settings;
        box.filter = PixelFilter{};
        RenderFis(**scene, box, &t);
        box_times.push_back(t);
        const std::vector<Sample> samples = TraceSamples(**scene, settings);
        splat = Splat(samples, filter, width, height, &t);
        splat_times.push_back(t);
      }
      const Errors fis_error = Compare(fis, reference), splat_error = Compare(splat, reference);
      const double trace = Median(box_times), add = Median(splat_times);
      csv << name << "," << radius << ",fis," << spp << "," << Median(fis_times) << ",,,"
          << fis_error.rmse << "," << fis_error.relmse << ",1,1,1\n";
      csv << name << "," << radius << ",splat," << spp << "," << trace + add << "," << trace << ","
          << add << "," << splat_error.rmse << "," << splat_error.relmse << "," << border(16) << ","
          << border(32) << "," << border(64) << "\n";
      std::cout << name << " spp " << spp << ": fis rmse " << fis_error.rmse << " ("
                << Median(fis_times) << " s), splat rmse " << splat_error.rmse << " (" << trace
                << " s trace + " << add << " s splat)\n";
    }
  }
  return 0;
}
