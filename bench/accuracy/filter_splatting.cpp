// The renderer's two estimators for wide pixel filters (common/types/render_settings.h,
// FilterEstimator): splatting, what jobs use, against filter importance sampling (FIS), on one
// scene and the filters with a radius past half a pixel. For each filter and samples per pixel:
//
//   error    RMSE and relMSE against a converged reference with the same filter (splatting at
//            --reference-spp; the two estimators converge to the same image, and the row
//            "fis_vs_splat_reference" says how close at that count). The image does not depend
//            on the tile size.
//   cost     the render's wall time (1 thread, median of --runs), FIS at tiles of 32 and
//            splatting at tiles of 16, 32 and 64: a splatting tile also traces the border of
//            TracedBorder pixels its filter reaches, (T + 2b)^2 / T^2 the samples of a T x T tile.
//            The box filter's time at tiles of 32 is the row "box".
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "common/types/pixel_filter.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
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

Image Render(const RenderScene& scene, const RenderSettings& settings, int tile, double* seconds) {
  FrameOptions options;
  options.tile_size = tile;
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
  csv << "filter,radius,estimator,spp,tile,seconds,rmse,relmse\n";
  std::vector<PixelFilter> filters(4);
  filters[0].type = PixelFilterType::kTent;
  filters[1].type = PixelFilterType::kGaussian;
  filters[2].type = PixelFilterType::kMitchell;
  filters[3].type = PixelFilterType::kLanczos;
  constexpr int kWholeImage = 1 << 20;
  const std::vector<int> splat_tiles = {16, 32, 64};
  for (const PixelFilter& filter : filters) {
    const std::string name(PixelFilterName(filter.type));
    const double radius = EffectiveRadius(filter);
    RenderSettings settings;
    settings.width = width;
    settings.height = height;
    settings.max_depth = max_depth;
    settings.filter = filter;
    settings.spp = reference_spp;
    const Image reference = Render(**scene, settings, kWholeImage, nullptr);
    RenderSettings fis = settings;
    fis.filter_estimator = FilterEstimator::kImportanceSampling;
    const Errors agreement = Compare(Render(**scene, fis, kWholeImage, nullptr), reference);
    csv << name << "," << radius << ",fis_vs_splat_reference," << reference_spp << ",,,"
        << agreement.rmse << "," << agreement.relmse << "\n";
    for (int spp : spps) {
      settings.spp = spp;
      fis.spp = spp;
      RenderSettings box = settings;
      box.filter = PixelFilter{};
      std::vector<double> fis_times, box_times;
      std::vector<std::vector<double>> splat_times(splat_tiles.size());
      Image fis_image, splat_image;
      // Interleaved, so that a slow spell of the machine hits every column alike.
      for (int run = 0; run < runs; ++run) {
        double t = 0;
        fis_image = Render(**scene, fis, 32, &t);
        fis_times.push_back(t);
        Render(**scene, box, 32, &t);
        box_times.push_back(t);
        for (size_t i = 0; i < splat_tiles.size(); ++i) {
          splat_image = Render(**scene, settings, splat_tiles[i], &t);
          splat_times[i].push_back(t);
        }
      }
      const Errors fis_error = Compare(fis_image, reference);
      const Errors splat_error = Compare(splat_image, reference);
      csv << name << "," << radius << ",box," << spp << ",32," << Median(box_times) << ",,\n";
      csv << name << "," << radius << ",fis," << spp << ",32," << Median(fis_times) << ","
          << fis_error.rmse << "," << fis_error.relmse << "\n";
      for (size_t i = 0; i < splat_tiles.size(); ++i) {
        csv << name << "," << radius << ",splat," << spp << "," << splat_tiles[i] << ","
            << Median(splat_times[i]) << "," << splat_error.rmse << "," << splat_error.relmse
            << "\n";
      }
      std::cout << name << " spp " << spp << ": fis rmse " << fis_error.rmse << " ("
                << Median(fis_times) << " s), splat rmse " << splat_error.rmse << " ("
                << Median(splat_times[1]) << " s at tiles of 32), box " << Median(box_times)
                << " s\n";
    }
  }
  return 0;
}
