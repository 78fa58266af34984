#include "common/types/pixel_filter.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <numbers>
#include <vector>

#include "absl/strings/str_cat.h"

namespace tilecast {
namespace {

struct NamedFilter {
  PixelFilterType type;
  std::string_view name;
};
constexpr std::array<NamedFilter, 5> kFilters = {{{PixelFilterType::kBox, "box"},
                                                  {PixelFilterType::kTent, "tent"},
                                                  {PixelFilterType::kGaussian, "gaussian"},
                                                  {PixelFilterType::kMitchell, "mitchell"},
                                                  {PixelFilterType::kLanczos, "lanczos"}}};

double Gaussian(double x, double sigma) {
  return std::exp(-x * x / (2.0 * sigma * sigma)) /
         std::sqrt(2.0 * std::numbers::pi * sigma * sigma);
}

// Mitchell and Netravali, "Reconstruction Filters in Computer Graphics" (1988), on [-2, 2].
double Mitchell1D(double x, double b, double c) {
  x = std::abs(x);
  if (x <= 1.0) {
    return ((12 - 9 * b - 6 * c) * x * x * x + (-18 + 12 * b + 6 * c) * x * x + (6 - 2 * b)) / 6;
  }
  if (x <= 2.0) {
    return ((-b - 6 * c) * x * x * x + (6 * b + 30 * c) * x * x + (-12 * b - 48 * c) * x +
            (8 * b + 24 * c)) /
           6;
  }
  return 0.0;
}

double Sinc(double x) {
  if (std::abs(x) < 1e-5) return 1.0 - x * x * std::numbers::pi * std::numbers::pi / 6.0;
  return std::sin(std::numbers::pi * x) / (std::numbers::pi * x);
}

absl::Status Invalid(std::string_view field, std::string_view rule, double got) {
  return absl::InvalidArgumentError(
      absl::StrCat("filter.", std::string(field), ": ", std::string(rule), ", got ", got));
}

}  // namespace

std::string_view PixelFilterName(PixelFilterType type) {
  for (const NamedFilter& f : kFilters) {
    if (f.type == type) return f.name;
  }
  return "unknown";
}

std::optional<PixelFilterType> PixelFilterFromName(std::string_view name) {
  for (const NamedFilter& f : kFilters) {
    if (f.name == name) return f.type;
  }
  return std::nullopt;
}

std::string PixelFilterNames() {
  std::string names;
  for (const NamedFilter& f : kFilters)
    absl::StrAppend(&names, names.empty() ? "" : ", ", std::string(f.name));
  return names;
}

double DefaultRadius(PixelFilterType type) {
  switch (type) {
    case PixelFilterType::kBox:
      return 0.5;
    case PixelFilterType::kTent:
      return 1.0;
    case PixelFilterType::kGaussian:
      return 1.5;
    case PixelFilterType::kMitchell:
      return 2.0;
    case PixelFilterType::kLanczos:
      return 3.0;
  }
  return 0.5;
}

double EffectiveRadius(const PixelFilter& filter) {
  return filter.radius > 0.0 ? filter.radius : DefaultRadius(filter.type);
}

bool IsUnitBox(const PixelFilter& filter) {
  return filter.type == PixelFilterType::kBox && EffectiveRadius(filter) == 0.5;
}

int SplatBorder(const PixelFilter& filter) {
  // A sample at q + j, j in [0, 1), is within the radius of p's centre p + 1/2 only if
  // |q - p| - 1/2 < radius.
  return std::max(0, int(std::ceil(EffectiveRadius(filter) - 0.5)));
}

absl::Status ValidatePixelFilter(const PixelFilter& filter) {
  if (PixelFilterName(filter.type) == "unknown") {
    return absl::InvalidArgumentError(
        absl::StrCat("filter.type: must be one of ", PixelFilterNames()));
  }
  if (!(filter.radius == 0.0 || (filter.radius > 0.0 && filter.radius <= kMaxFilterRadius))) {
    return Invalid(
        "radius",
        absl::StrCat("must be 0 (the type's default) or in (0, ", kMaxFilterRadius, "] pixels"),
        filter.radius);
  }
  if (filter.type == PixelFilterType::kGaussian) {
    if (!(filter.sigma > 0.0 && filter.sigma <= kMaxFilterRadius)) {
      return Invalid("sigma", absl::StrCat("must be in (0, ", kMaxFilterRadius, "] pixels"),
                     filter.sigma);
    }
    // Below this the truncated Gaussian is all but zero inside its radius.
    if (EffectiveRadius(filter) < 0.1 * filter.sigma) {
      return Invalid("radius", "must be at least sigma / 10", EffectiveRadius(filter));
    }
  }
  if (filter.type == PixelFilterType::kMitchell) {
    if (!(filter.b >= 0.0 && filter.b <= 1.0)) return Invalid("b", "must be in [0, 1]", filter.b);
    if (!(filter.c >= 0.0 && filter.c <= 1.0)) return Invalid("c", "must be in [0, 1]", filter.c);
  }
  return absl::OkStatus();
}

FilterProfile::FilterProfile(const PixelFilter& filter)
    : filter_(filter), radius_(EffectiveRadius(filter)) {
  if (filter.type == PixelFilterType::kGaussian) gaussian_floor_ = Gaussian(radius_, filter.sigma);
  // Composite Simpson over [-radius, radius]. The Mitchell and box kinks and Lanczos' zeros sit
  // on interval boundaries or are smooth enough that 4096 intervals leave < 1e-9 error.
  constexpr int kIntervals = 4096;
  const double h = 2.0 * radius_ / kIntervals;
  double sum = Raw(-radius_) + Raw(radius_);
  for (int i = 1; i < kIntervals; ++i) sum += (i % 2 == 1 ? 4.0 : 2.0) * Raw(-radius_ + i * h);
  const double integral = sum * h / 3.0;
  normalisation_ = integral > 0.0 ? 1.0 / integral : 1.0;
  // The entry past the radius holds the value at the radius, so that the last interval before
  // it interpolates towards the filter's own edge (0, or the box's constant).
  table_.resize(size_t(std::ceil(radius_ * kTablePerPixel)) + 1);
  for (size_t i = 0; i < table_.size(); ++i) {
    table_[i] = float((*this)(std::min(radius_, double(i) / kTablePerPixel)));
  }
}

float FilterProfile::Lookup(float x) const {
  if (!(std::abs(double(x)) <= radius_)) return 0.0f;
  const float at = std::abs(x) * float(kTablePerPixel);
  const size_t i = std::min(size_t(at), table_.size() - 2);
  // Entries lie 1 / kTablePerPixel apart, except the last, which is at the radius.
  const float next = i + 2 == table_.size() ? float(radius_ * kTablePerPixel) : float(i + 1);
  const float t = next > float(i) ? std::min(1.0f, (at - float(i)) / (next - float(i))) : 0.0f;
  return table_[i] + t * (table_[i + 1] - table_[i]);
}

std::shared_ptr<const FilterProfile> SharedFilterProfile(const PixelFilter& filter) {
  static std::mutex mutex;
  // Most recent last. Few filters are in use at once; 16 covers any real mix.
  static std::vector<std::shared_ptr<const FilterProfile>> cache;
  std::lock_guard lock(mutex);
  for (auto it = cache.begin(); it != cache.end(); ++it) {
    if ((*it)->filter() == filter) {
      std::shared_ptr<const FilterProfile> found = *it;
      cache.erase(it);
      cache.push_back(found);
      return found;
    }
  }
  constexpr size_t kCachedFilters = 16;
  if (cache.size() == kCachedFilters) cache.erase(cache.begin());
  cache.push_back(std::make_shared<const FilterProfile>(filter));
  return cache.back();
}

double FilterProfile::Raw(double x) const {
  if (std::abs(x) > radius_) return 0.0;
  switch (filter_.type) {
    case PixelFilterType::kBox:
      return 1.0;
    case PixelFilterType::kTent:
      return radius_ - std::abs(x);
    case PixelFilterType::kGaussian:
      return std::max(0.0, Gaussian(x, filter_.sigma) - gaussian_floor_);
    case PixelFilterType::kMitchell:
      return Mitchell1D(2.0 * x / radius_, filter_.b, filter_.c);
    case PixelFilterType::kLanczos:
      return Sinc(x) * Sinc(x / radius_);
  }
  return 0.0;
}

}  // namespace tilecast
