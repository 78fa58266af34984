#include "worker/core/texture.h"

#include <algorithm>
#include <cmath>

namespace tilecast {
namespace {

// (-1)^floor(x): +1 in even cells, -1 in odd ones. fmod keeps the parity right for any finite
// coordinate, where a cast to an integer would overflow.
double SquareWave(double x) { return std::abs(std::fmod(std::floor(x), 2.0)) == 0.0 ? 1.0 : -1.0; }

// Integral of SquareWave from 0 to x: a triangle wave of period 2 between 0 and 1.
double SquareWaveIntegral(double x) {
  const double y = x - 2.0 * std::floor(0.5 * x);  // In [0, 2).
  return 1.0 - std::abs(y - 1.0);
}

// Mean of SquareWave over [x - width / 2, x + width / 2].
double FilteredSquareWave(double x, double width) {
  if (!(width > 1e-9)) return SquareWave(x);
  if (width >= 2.0 * 64) return 0.0;  // Many periods: their mean, and no cancellation error.
  return (SquareWaveIntegral(x + 0.5 * width) - SquareWaveIntegral(x - 0.5 * width)) / width;
}

}  // namespace

Rgb EvaluateChecker(const TextureSite& site, double footprint) {
  // The checker is the product of one square wave per axis, so its box-filtered value is the
  // product of the filtered waves: exact for a box footprint aligned with the lattice.
  double parity = 1.0;
  for (int axis = 0; axis < site.axes; ++axis) {
    parity *= FilteredSquareWave(site.cells[axis], footprint * site.cells_per_length[axis]);
  }
  const CheckerTexture& c = *site.checker;
  if (parity == 1.0) return c.color0;  // Point sampled, or a footprint inside one cell.
  if (parity == -1.0) return c.color1;
  const float mix = float(0.5 * (1.0 + parity));  // 1: all color0; 0: all color1.
  return c.color1 + (c.color0 - c.color1) * mix;
}

}  // namespace tilecast
