#include "worker/core/filter_sampler.h"

#include <algorithm>
#include <cmath>
#include <memory>

namespace tilecast {

FilterSampler::FilterSampler(const PixelFilter& filter)
    : unit_box_(IsUnitBox(filter)), radius_(EffectiveRadius(filter)) {
  if (unit_box_) {  // Never sampled: the jitter is used as it is.
    cdf_ = {0.0, 1.0};
    negative_ = {false};
    bin_width_ = 1.0;
    return;
  }
  const std::shared_ptr<const FilterProfile> shared = SharedFilterProfile(filter);
  const FilterProfile& profile = *shared;
  const int bins = std::max(1, int(std::ceil(2.0 * radius_ * kBinsPerPixel)));
  bin_width_ = 2.0 * radius_ / bins;
  cdf_.assign(size_t(bins) + 1, 0.0);
  negative_.assign(size_t(bins), false);
  for (int i = 0; i < bins; ++i) {
    // The bin's value is the filter at its centre: the piecewise-constant filter that is
    // actually sampled differs from the true one by less than 1/64 pixel of its slope.
    const double value = profile(-radius_ + (i + 0.5) * bin_width_);
    negative_[size_t(i)] = value < 0.0;
    cdf_[size_t(i) + 1] = cdf_[size_t(i)] + std::abs(value) * bin_width_;
  }
}

float FilterSampler::Sample(float u, float* offset) const {
  const double target = double(u) * cdf_.back();
  // The bin whose mass holds `target`; bins of zero mass are never chosen.
  const auto above = std::upper_bound(cdf_.begin(), cdf_.end(), target);
  const size_t bin =
      size_t(std::clamp<ptrdiff_t>(above - cdf_.begin() - 1, 0, ptrdiff_t(negative_.size()) - 1));
  const double mass = cdf_[bin + 1] - cdf_[bin];
  const double within = mass > 0.0 ? std::clamp((target - cdf_[bin]) / mass, 0.0, 1.0) : 0.5;
  *offset = float(-radius_ + (double(bin) + within) * bin_width_);
  return negative_[bin] ? -1.0f : 1.0f;
}

}  // namespace tilecast
