// DecodeSrgb (image_io.h): built into both the front and the module, which reads sRGB files.
#include <cmath>

#include "worker/image/image_io.h"

namespace tilecast {

float DecodeSrgb(float encoded) {
  return encoded <= 0.04045f ? encoded / 12.92f : std::pow((encoded + 0.055f) / 1.055f, 2.4f);
}

}  // namespace tilecast
