// Pixel reconstruction filters: which weighting of the image plane around a pixel's centre its
// value stands for. Plain values shared by the renderer core (which splats samples with them,
// worker/core/render_tile.cpp, or samples them, worker/core/filter_sampler.h), the scene loader,
// the CLI and the coordinator. No Embree, no gRPC.
//
// All filters are separable, f(x, y) = f1(x) f1(y), with x and y in pixels from the pixel's
// centre and f1 zero beyond `radius`; the formulas are pbrt-v4's (Physically Based Rendering,
// 4th ed., 8.8), each normalised here so that its integral over the plane is 1.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"

namespace tilecast {

enum class PixelFilterType { kBox, kTent, kGaussian, kMitchell, kLanczos };

// Names as written in scene files, on the command line and in docs: "box", "tent", "gaussian",
// "mitchell", "lanczos".
std::string_view PixelFilterName(PixelFilterType type);
std::optional<PixelFilterType> PixelFilterFromName(std::string_view name);
// "box, tent, gaussian, mitchell, lanczos", for error messages.
std::string PixelFilterNames();

inline constexpr double kMaxFilterRadius = 8.0;  // Pixels; past this a filter is a blur.

struct PixelFilter {
  PixelFilterType type = PixelFilterType::kBox;
  // Half-width in pixels; 0 means the type's default (DefaultRadius). Box 0.5 is one pixel: the
  // filter every image had before filters existed, and still the default.
  double radius = 0.0;
  double sigma = 0.5;  // Gaussian: standard deviation in pixels.
  // Mitchell-Netravali B and C; the default 1/3, 1/3 is their recommended compromise.
  double b = 1.0 / 3.0;
  double c = 1.0 / 3.0;

  bool operator==(const PixelFilter&) const = default;
};

// pbrt-v4's defaults: box 0.5, tent 1, Gaussian 1.5, Mitchell 2, Lanczos 3 (its lobe count).
double DefaultRadius(PixelFilterType type);
// The radius in effect: `radius`, or the type's default when it is 0.
double EffectiveRadius(const PixelFilter& filter);

// True when the filter is the one-pixel box: every camera sample then weighs the same, and the
// renderer keeps its plain average (bit-identical to images made before filters existed).
bool IsUnitBox(const PixelFilter& filter);

// How far beyond its own pixel a sample reaches when splatted. A splatted sample counts for the
// pixels whose centres are closer than the radius, per axis (the support is open, so a sample
// exactly at the radius counts for none); one inside pixel q can then reach pixel p only if
// |q - p| <= SplatBorder = ceil(radius - 1/2). A tile traces a border this wide around itself.
int SplatBorder(const PixelFilter& filter);

// Checks the values, naming the offending one as "filter.<field>" (callers prefix their own
// path, e.g. "settings." or "render.").
absl::Status ValidatePixelFilter(const PixelFilter& filter);

// One-dimensional filter f1 at `x` pixels from the centre, normalised: the integral of f1 over
// the line is 1, so the 2D filter f1(x) f1(y) integrates to 1 over the plane. Mitchell and
// Lanczos are negative in places. Requires a valid filter. Building one integrates the filter
// and tabulates it (thousands of evaluations): renderers share one per filter
// (SharedFilterProfile).
class FilterProfile {
 public:
  explicit FilterProfile(const PixelFilter& filter);
  const PixelFilter& filter() const { return filter_; }
  double radius() const { return radius_; }
  double operator()(double x) const { return Raw(x) * normalisation_; }
  // f1 interpolated linearly in a table of kTablePerPixel entries per pixel: within ~1e-6 of
  // f1(0) for these filters, and a table read instead of two sines (Lanczos) or an exp.
  float Lookup(float x) const;

  static constexpr int kTablePerPixel = 1024;

 private:
  double Raw(double x) const;  // Unnormalised, as pbrt-v4 writes it.

  PixelFilter filter_;
  double radius_;
  double gaussian_floor_ = 0.0;  // Gaussian: its value at the radius, subtracted (pbrt-v4).
  double normalisation_ = 1.0;
  std::vector<float> table_;  // f1(i / kTablePerPixel), i >= 0.
};

// The profile of `filter`, built once per process and filter (the most recent 16 are kept);
// thread-safe. What the renderer's tiles use, so that a tile does not pay for building one.
std::shared_ptr<const FilterProfile> SharedFilterProfile(const PixelFilter& filter);

}  // namespace tilecast
