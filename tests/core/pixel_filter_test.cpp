// Pixel reconstruction filters: their normalisation and shape against textbook formulas written
// out here, the importance sampler's distribution, the rendered profile of a step edge and
// bit-identical images at every tile size with both estimators (splatting, what jobs use, and
// filter importance sampling), splatting at 1 spp as a convolution of the pixel centres, and the
// validation messages.
#include "common/types/pixel_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "tests/core/test_scenes.h"
#include "worker/core/camera.h"
#include "worker/core/filter_sampler.h"

namespace tilecast {
namespace {

using testing::AddMaterial;
using testing::AddQuad;
using testing::Build;
using testing::Emissive;
using testing::RenderWhole;
using testing::Settings;

PixelFilter Filter(PixelFilterType type, double radius = 0.0) {
  PixelFilter filter;
  filter.type = type;
  filter.radius = radius;
  return filter;
}

// The unnormalised 1D filters, written from the papers independently of pixel_filter.cpp.
double TextbookFilter(const PixelFilter& f, double x) {
  const double r = EffectiveRadius(f);
  if (std::abs(x) > r) return 0.0;
  const double ax = std::abs(x);
  switch (f.type) {
    case PixelFilterType::kBox:
      return 1.0;
    case PixelFilterType::kTent:
      return 1.0 - ax / r;
    case PixelFilterType::kGaussian:
      return std::exp(-x * x / (2 * f.sigma * f.sigma)) -
             std::exp(-r * r / (2 * f.sigma * f.sigma));
    case PixelFilterType::kMitchell: {
      const double t = 2.0 * ax / r, b = f.b, c = f.c;
      if (t < 1.0) {
        return (12 - 9 * b - 6 * c) * t * t * t - (18 - 12 * b - 6 * c) * t * t + (6 - 2 * b);
      }
      return (-b - 6 * c) * t * t * t + (6 * b + 30 * c) * t * t - (12 * b + 48 * c) * t +
             (8 * b + 24 * c);
    }
    case PixelFilterType::kLanczos: {
      const auto sinc = [](double v) {
        return v == 0.0 ? 1.0 : std::sin(std::numbers::pi * v) / (std::numbers::pi * v);
      };
      return sinc(x) * sinc(x / r);
    }
  }
  return 0.0;
}

// Midpoint rule, fine enough for 1e-6 on these piecewise-smooth functions.
template <typename F>
double Integrate(F f, double from, double to, int steps = 200000) {
  const double h = (to - from) / steps;
  double sum = 0.0;
  for (int i = 0; i < steps; ++i) sum += f(from + (i + 0.5) * h);
  return sum * h;
}

std::vector<PixelFilter> AllFilters() {
  std::vector<PixelFilter> filters;
  for (PixelFilterType type :
       {PixelFilterType::kBox, PixelFilterType::kTent, PixelFilterType::kGaussian,
        PixelFilterType::kMitchell, PixelFilterType::kLanczos}) {
    filters.push_back(Filter(type));  // The defaults.
  }
  filters.push_back(Filter(PixelFilterType::kBox, 1.0));
  filters.push_back(Filter(PixelFilterType::kTent, 1.7));
  PixelFilter wide_gaussian = Filter(PixelFilterType::kGaussian, 2.0);
  wide_gaussian.sigma = 0.8;
  filters.push_back(wide_gaussian);
  PixelFilter catmull_rom = Filter(PixelFilterType::kMitchell);
  catmull_rom.b = 0.0;
  catmull_rom.c = 0.5;
  filters.push_back(catmull_rom);
  filters.push_back(Filter(PixelFilterType::kLanczos, 2.0));
  // Inside its pixel: importance sampled even when splatting is asked for.
  filters.push_back(Filter(PixelFilterType::kGaussian, 0.45));
  return filters;
}

std::vector<std::pair<FilterEstimator, std::string>> Estimators() {
  return {{FilterEstimator::kSplat, "splat"},
          {FilterEstimator::kImportanceSampling, "importance sampling"}};
}

std::string Describe(const PixelFilter& f) {
  return std::string(PixelFilterName(f.type)) + " r " + std::to_string(EffectiveRadius(f));
}

TEST(PixelFilter, EveryFilterIntegratesToOneAndHasItsTextbookShape) {
  for (const PixelFilter& f : AllFilters()) {
    ASSERT_TRUE(ValidatePixelFilter(f).ok()) << Describe(f);
    const FilterProfile profile(f);
    const double r = profile.radius();
    const double line = Integrate([&](double x) { return profile(x); }, -r, r);
    EXPECT_NEAR(line, 1.0, 1e-6) << Describe(f);
    // In 2D the filter is f1(x) f1(y): its integral over the plane is the square.
    EXPECT_NEAR(line * line, 1.0, 2e-6) << Describe(f);
    // Same shape as the textbook formula: a constant ratio everywhere it is not ~0.
    const double scale = profile(0.0) / TextbookFilter(f, 0.0);
    for (double x = -r * 1.1; x <= r * 1.1; x += r / 37.0) {
      EXPECT_NEAR(profile(x), scale * TextbookFilter(f, x), 1e-9) << Describe(f) << " x " << x;
    }
    // The table splatting reads: close to the exact value everywhere, 0 beyond the radius.
    for (double x = -r * 1.1; x <= r * 1.1; x += r / 1013.0) {
      EXPECT_NEAR(profile.Lookup(float(x)), profile(x), 2e-6 * profile(0.0))
          << Describe(f) << " x " << x;
    }
  }
}

TEST(PixelFilter, SamplerDrawsOffsetsDistributedAsTheFilter) {
  for (const PixelFilter& f : AllFilters()) {
    const FilterProfile profile(f);
    const FilterSampler sampler(f);
    const double r = profile.radius();
    // E[w * g(x)] * integral |f| = integral f g: checked for g = 1, x^2 and x^4 on stratified u.
    const double abs_mass = Integrate([&](double x) { return std::abs(profile(x)); }, -r, r);
    constexpr int kSamples = 1 << 18;
    double m0 = 0, m2 = 0, m4 = 0, sum_x = 0;
    for (int i = 0; i < kSamples; ++i) {
      float offset = 0;
      const double w = sampler.Sample((float(i) + 0.5f) / kSamples, &offset);
      ASSERT_LE(std::abs(offset), r + 1e-6) << Describe(f);
      const double x = offset;
      m0 += w;
      m2 += w * x * x;
      m4 += w * x * x * x * x;
      sum_x += x;
    }
    const double norm = abs_mass / kSamples;
    EXPECT_NEAR(m0 * norm, 1.0, 1e-3) << Describe(f);
    const double want2 = Integrate([&](double x) { return x * x * profile(x); }, -r, r);
    const double want4 = Integrate([&](double x) { return x * x * x * x * profile(x); }, -r, r);
    EXPECT_NEAR(m2 * norm, want2, 2e-3 * std::max(1.0, std::abs(want2))) << Describe(f);
    EXPECT_NEAR(m4 * norm, want4, 5e-3 * std::max(1.0, std::abs(want4))) << Describe(f);
    EXPECT_NEAR(sum_x / kSamples, 0.0, 1e-3) << Describe(f);  // Symmetric.
  }
}

// An emitting half-plane x < X0 seen straight on: the image of a step edge at image column u0.
// A pixel centred at c then has the value of the filter's cumulative integral at u0 - c.
void ExpectStepEdgeProfile(int width, double edge_column) {
  constexpr int kHeight = 3;
  SceneDesc desc;
  desc.camera.eye = {0, 0, 0};
  desc.camera.look_at = {0, 0, -1};
  desc.camera.vfov_deg = 10;
  const Camera camera(desc.camera, width, kHeight);
  const auto plane_x = [&](double u) {
    const glm::vec3 dir = camera.ConstructRayThroughPixel(float(u), 1.5f).dir;
    return double(dir.x) / -double(dir.z);
  };
  const double x0 = plane_x(0), x1 = plane_x(width);  // The plane z = -1 maps linearly.
  const double edge = x0 + edge_column / width * (x1 - x0);
  AddQuad(desc, {-10, -10, -1}, {edge + 10, 0, 0}, {0, 20, 0},
          AddMaterial(desc, Emissive(Rgb(1.0f))));
  const auto scene = Build(desc);

  for (const auto& [estimator, estimator_name] : Estimators()) {
    for (const PixelFilter& f : AllFilters()) {
      SCOPED_TRACE(estimator_name);
      RenderSettings settings = Settings(width, kHeight, /*spp=*/8192, /*max_depth=*/0);
      settings.filter = f;
      settings.filter_estimator = estimator;
      const Image image = RenderWhole(*scene, settings);
      const double r = EffectiveRadius(f);
      const double mass = Integrate([&](double s) { return TextbookFilter(f, s); }, -r, r);
      for (int x = 0; x < width; ++x) {
        const double t = edge_column - (x + 0.5);
        const double expected = t >= r ? 1.0
                                       : Integrate([&](double s) { return TextbookFilter(f, s); },
                                                   -r, std::max(-r, t), 20000) /
                                             mass;
        EXPECT_NEAR(image.pixel(x, 1)[0], expected, 3e-3)
            << Describe(f) << " edge at " << edge_column << ", column " << x;
      }
    }
  }
}

// 16 px leave flat columns on both sides of the widest filter (Lanczos, radius 3).
TEST(PixelFilter, StepEdgeHasTheAnalyticFilteredProfile) {
  ExpectStepEdgeProfile(16, 8.3);  // Not on a pixel edge.
}

// The filter of a pixel at the image's edge reaches past it, and what lies there counts: an edge
// 0.7 px inside the image gives the first columns the same profile as anywhere else.
TEST(PixelFilter, StepEdgeAtTheImageBorderCountsWhatLiesBeyondIt) { ExpectStepEdgeProfile(8, 0.7); }

std::string Bytes(const Image& image) {
  return std::string(reinterpret_cast<const char*>(image.rgba.data()),
                     image.rgba.size() * sizeof(float));
}

SceneDesc SphereOnAFloor() {
  SceneDesc desc;
  desc.camera.eye = {0, 1, 4};
  desc.camera.look_at = {0, 0.5, 0};
  desc.background = Rgb(0.1f, 0.2f, 0.4f);
  const uint32_t white = AddMaterial(desc, testing::Diffuse(Rgb(0.8f)));
  AddQuad(desc, {-4, 0, 4}, {8, 0, 0}, {0, 0, -8}, white);
  desc.spheres.push_back({{0, 0.7, 0}, 0.7, white});
  LightDesc lamp;
  lamp.position = {2, 3, 2};
  lamp.intensity = 30;
  desc.lights.push_back(lamp);
  return desc;
}

TEST(PixelFilter, EveryFilterGivesTheSameBitsForTileSizes1And7And64AndWhole) {
  const auto scene = Build(SphereOnAFloor());
  for (const auto& [estimator, estimator_name] : Estimators()) {
    for (const PixelFilter& f : AllFilters()) {
      SCOPED_TRACE(estimator_name);
      // Odd sizes: tiles of 7 and 64 end inside the last packet and inside the border.
      RenderSettings settings = Settings(71, 45, /*spp=*/4);
      settings.filter = f;
      settings.filter_estimator = estimator;
      std::string reference;
      for (int tile : {1 << 20, 1, 7, 64}) {
        FrameOptions options;
        options.tile_size = tile;
        options.threads = tile == 1 << 20 ? 1 : 2;
        const auto frame = RenderFrame(*scene, settings, options);
        ASSERT_TRUE(frame.ok()) << frame.status();
        if (reference.empty()) {
          reference = Bytes(frame->image);
        } else {
          EXPECT_EQ(Bytes(frame->image), reference) << Describe(f) << " tile " << tile;
        }
      }
      if (!IsUnitBox(f)) {  // The filter reaches the image: it differs from the box's.
        RenderSettings box = settings;
        box.filter = PixelFilter{};
        EXPECT_NE(Bytes(RenderWhole(*scene, box)), reference) << Describe(f);
      }
    }
  }
}

// With one sample per pixel, at its centre, splatting is a discrete convolution of the
// box-filtered image (whose pixels are those centre samples) with the filter's weights at
// integer offsets, normalised by their sum. Checked on pixels whose neighbourhood lies inside
// the image (the splatted image also traces centres outside it).
TEST(PixelFilter, SplattingOneSamplePerPixelConvolvesThePixelCentres) {
  const auto scene = Build(SphereOnAFloor());
  const RenderSettings box = Settings(48, 36, /*spp=*/1);
  const Image centres = RenderWhole(*scene, box);
  for (const PixelFilter& f : AllFilters()) {
    if (IsUnitBox(f)) continue;
    RenderSettings settings = box;
    settings.filter = f;
    const Image image = RenderWhole(*scene, settings);
    const double r = EffectiveRadius(f);
    const int reach = int(std::ceil(r)) - 1;  // Integer offsets strictly inside the radius.
    double max_error = 0.0;
    for (int y = reach; y < box.height - reach; ++y) {
      for (int x = reach; x < box.width - reach; ++x) {
        double sum[3] = {0, 0, 0}, weight_sum = 0;
        for (int dy = -reach; dy <= reach; ++dy) {
          for (int dx = -reach; dx <= reach; ++dx) {
            if (std::abs(dx) >= r || std::abs(dy) >= r) continue;
            const double w = TextbookFilter(f, dx) * TextbookFilter(f, dy);
            for (int c = 0; c < 3; ++c) sum[c] += w * centres.pixel(x + dx, y + dy)[c];
            weight_sum += w;
          }
        }
        for (int c = 0; c < 3; ++c) {
          max_error = std::max(max_error, std::abs(image.pixel(x, y)[c] - sum[c] / weight_sum));
        }
      }
    }
    EXPECT_LT(max_error, 1e-5) << Describe(f);
  }
}

// A splatting tile traces the border its filter reaches; at 1 spp the samples sit on pixel
// centres, and filters that are zero at every integer offset reach no neighbour: their image is
// the box's, bit for bit, at the box's cost.
TEST(PixelFilter, SplattingTracesOnlyTheBorderItsFilterReaches) {
  const auto at = [](const PixelFilter& f, int spp) {
    RenderSettings settings = Settings(8, 8, spp);
    settings.filter = f;
    return TracedBorder(settings);
  };
  EXPECT_EQ(at(Filter(PixelFilterType::kBox), 4), 0);
  EXPECT_EQ(at(Filter(PixelFilterType::kTent), 4), 1);
  EXPECT_EQ(at(Filter(PixelFilterType::kGaussian), 4), 1);
  EXPECT_EQ(at(Filter(PixelFilterType::kMitchell), 4), 2);
  EXPECT_EQ(at(Filter(PixelFilterType::kLanczos), 4), 3);
  EXPECT_EQ(at(Filter(PixelFilterType::kTent, 1.7), 4), 2);
  EXPECT_EQ(at(Filter(PixelFilterType::kGaussian, 0.45), 4), 0);  // Importance sampled.
  EXPECT_EQ(at(Filter(PixelFilterType::kTent), 1), 0);
  EXPECT_EQ(at(Filter(PixelFilterType::kLanczos), 1), 0);
  EXPECT_EQ(at(Filter(PixelFilterType::kGaussian), 1), 1);  // exp(-2) - exp(-4.5) at 1 px.
  EXPECT_EQ(at(Filter(PixelFilterType::kMitchell), 1), 1);  // B / 18 at 1 px, 0 at 2.
  RenderSettings importance = Settings(8, 8, 4);
  importance.filter = Filter(PixelFilterType::kLanczos);
  importance.filter_estimator = FilterEstimator::kImportanceSampling;
  EXPECT_EQ(TracedBorder(importance), 0);

  const auto scene = Build(SphereOnAFloor());
  const RenderSettings box = Settings(40, 30, /*spp=*/1);
  const std::string box_bits = Bytes(RenderWhole(*scene, box));
  for (PixelFilterType type : {PixelFilterType::kTent, PixelFilterType::kLanczos}) {
    RenderSettings settings = box;
    settings.filter = Filter(type);
    EXPECT_EQ(Bytes(RenderWhole(*scene, settings)), box_bits) << PixelFilterName(type);
  }
}

// Splatting shares each sample between neighbouring pixels; at equal samples its image is closer
// to the converged one than filter importance sampling's, most for negative lobes (the
// measurement behind making it the default: bench/results/filter_splatting.md).
TEST(PixelFilter, SplattingIsCloserToTheConvergedImageThanImportanceSampling) {
  const auto scene = Build(SphereOnAFloor());
  PixelFilter mitchell = Filter(PixelFilterType::kMitchell);
  for (const PixelFilter& f : {Filter(PixelFilterType::kGaussian), mitchell}) {
    RenderSettings settings = Settings(48, 36, /*spp=*/256);
    settings.filter = f;
    const Image converged = RenderWhole(*scene, settings);
    settings.spp = 4;
    const Image splatted = RenderWhole(*scene, settings);
    settings.filter_estimator = FilterEstimator::kImportanceSampling;
    const Image importance = RenderWhole(*scene, settings);
    const auto rmse = [&](const Image& image) {
      double sum = 0;
      for (size_t i = 0; i < image.rgba.size(); ++i) {
        const double d = double(image.rgba[i]) - converged.rgba[i];
        sum += d * d;
      }
      return std::sqrt(sum / double(image.rgba.size()));
    };
    EXPECT_LT(rmse(splatted), 0.5 * rmse(importance))
        << Describe(f) << ": splatting " << rmse(splatted) << ", importance sampling "
        << rmse(importance);
  }
}

TEST(PixelFilter, ValidationNamesTheField) {
  const auto message = [](const PixelFilter& f) {
    RenderSettings settings;
    settings.filter = f;
    return std::string(ValidateRenderSettings(settings).message());
  };
  PixelFilter f = Filter(PixelFilterType::kTent, -1);
  EXPECT_EQ(message(f),
            "filter.radius: must be 0 (the type's default) or in (0, 8] pixels, got -1");
  f.radius = 9;
  EXPECT_EQ(message(f), "filter.radius: must be 0 (the type's default) or in (0, 8] pixels, got 9");
  f = Filter(PixelFilterType::kGaussian);
  f.sigma = 0;
  EXPECT_EQ(message(f), "filter.sigma: must be in (0, 8] pixels, got 0");
  f = Filter(PixelFilterType::kMitchell);
  f.b = 1.5;
  EXPECT_EQ(message(f), "filter.b: must be in [0, 1], got 1.5");
  f.b = 0.3;
  f.c = -0.1;
  EXPECT_EQ(message(f), "filter.c: must be in [0, 1], got -0.1");
  f = Filter(PixelFilterType(17));
  EXPECT_EQ(message(f), "filter.type: must be one of box, tent, gaussian, mitchell, lanczos");
  RenderSettings settings;
  settings.filter_estimator = FilterEstimator(5);
  EXPECT_EQ(ValidateRenderSettings(settings).message(),
            "filter_estimator: must be splat or importance sampling");
  EXPECT_EQ(PixelFilterFromName("mitchell"), PixelFilterType::kMitchell);
  EXPECT_EQ(PixelFilterFromName("Mitchell"), std::nullopt);
}

}  // namespace
}  // namespace tilecast
