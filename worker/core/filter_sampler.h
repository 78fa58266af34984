// Filter importance sampling (pbrt-v4, 5.4.3): each camera sample's offset from its pixel's
// centre is drawn from the pixel filter itself, and the pixel is the weighted mean of its own
// samples. No sample is shared between pixels, so tiles need no border; the cost over the box
// filter is one table lookup per sample. Jobs use it only for filters within one pixel (radius
// <= 1/2); wider ones are splatted, which is less noisy at equal samples (FilterEstimator).
#pragma once

#include <vector>

#include "common/types/pixel_filter.h"

namespace tilecast {

class FilterSampler {
 public:
  // Requires a valid filter (ValidatePixelFilter).
  explicit FilterSampler(const PixelFilter& filter);

  // The one-pixel box: offsets are the stratified jitter itself and every weight is 1.
  bool unit_box() const { return unit_box_; }

  // Maps a uniform u in [0, 1) to an offset in pixels from the pixel's centre, distributed as
  // |f1| (tabulated in kBinsPerPixel bins per pixel of width), and returns the sample's weight
  // f1 / |f1|: +1, or -1 in a negative lobe (Mitchell, Lanczos). A sample at 2D offset (x, y)
  // weighs the product of its two 1D weights.
  float Sample(float u, float* offset) const;

  // The integral of |f| over the plane (1 without negative lobes): (1/N) sum w_i L_i times this
  // is an unbiased estimate of the filtered pixel.
  float abs_integral() const { return float(cdf_.back() * cdf_.back()); }

  static constexpr int kBinsPerPixel = 64;

 private:
  bool unit_box_;
  double radius_;
  double bin_width_;
  std::vector<double> cdf_;     // cdf_[i]: mass of bins [0, i); cdf_.back() is the total.
  std::vector<bool> negative_;  // Per bin: the filter is negative there.
};

}  // namespace tilecast
