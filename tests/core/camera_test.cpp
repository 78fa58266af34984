#include "worker/core/camera.h"

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <random>

namespace tilecast {
namespace {

void ExpectDirection(const Ray& ray, glm::dvec3 expected) {
  expected = glm::normalize(expected);
  EXPECT_NEAR(ray.dir.x, expected.x, 1e-6);
  EXPECT_NEAR(ray.dir.y, expected.y, 1e-6);
  EXPECT_NEAR(ray.dir.z, expected.z, 1e-6);
  EXPECT_EQ(ray.origin, glm::vec3(0.0f));  // Render space: the eye is the origin.
}

TEST(CameraTest, PixelCentresOfA4x2ImageAt90Degrees) {
  CameraDesc desc;
  desc.eye = {0, 0, 0};
  desc.look_at = {0, 0, -1};
  desc.up = {0, 1, 0};
  desc.vfov_deg = 90.0;             // tan(45) = 1: the image plane at z=-1 spans y in [-1, 1].
  const Camera camera(desc, 4, 2);  // Aspect 2: x spans [-2, 2].
  // Pixel (0, 0) centre is at image position (0.5, 0.5) -> plane point (-1.5, 0.5, -1).
  ExpectDirection(camera.ConstructRayThroughPixel(0.5f, 0.5f), {-1.5, 0.5, -1});
  ExpectDirection(camera.ConstructRayThroughPixel(3.5f, 1.5f), {1.5, -0.5, -1});
  // The image centre looks straight along the view direction.
  ExpectDirection(camera.ConstructRayThroughPixel(2.0f, 1.0f), {0, 0, -1});
  // Corners of the image.
  ExpectDirection(camera.ConstructRayThroughPixel(0.0f, 0.0f), {-2, 1, -1});
  ExpectDirection(camera.ConstructRayThroughPixel(4.0f, 2.0f), {2, -1, -1});
}

TEST(CameraTest, BasisFollowsEyeLookAtAndUp) {
  CameraDesc desc;
  desc.eye = {10, 0, 0};
  desc.look_at = {0, 0, 0};  // Looking along -x.
  desc.up = {0, 0, 2};       // Up is +z (length does not matter).
  desc.vfov_deg = 60.0;
  const Camera camera(desc, 1, 1);
  ExpectDirection(camera.ConstructRayThroughPixel(0.5f, 0.5f), {-1, 0, 0});
  // Right = forward x up = (-1,0,0) x (0,0,1) = (0,1,0). Top-left corner of a square image:
  const double t = std::tan(glm::radians(30.0));
  ExpectDirection(camera.ConstructRayThroughPixel(0.0f, 0.0f), {-1, -t, t});
}

// The packet path (SIMD across lanes) must give each lane exactly the single ray, or an image
// would change with which path traced it.
TEST(CameraTest, PacketRaysAreTheSingleRaysBitForBit) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coordinate(-1e3, 1e3);
  std::uniform_real_distribution<double> fov(1.0, 179.0);
  for (int trial = 0; trial < 200; ++trial) {
    CameraDesc desc;
    desc.eye = {coordinate(rng), coordinate(rng), coordinate(rng)};
    desc.look_at = desc.eye + glm::dvec3(coordinate(rng), coordinate(rng), coordinate(rng) + 1e-3);
    desc.up = {0, 1, 0};
    desc.vfov_deg = fov(rng);
    const int width = 1 + trial * 37 % 4000, height = 1 + trial * 53 % 3000;
    const Camera camera(desc, width, height);
    std::uniform_real_distribution<float> px(-8.0f, float(width) + 8.0f), py(0.0f, float(height));
    float xs[RayPacket::kSize], ys[RayPacket::kSize];
    for (int i = 0; i < RayPacket::kSize; ++i) {
      xs[i] = px(rng);
      ys[i] = py(rng);
    }
    RayPacket packet;
    camera.ConstructRaysThroughPixels(xs, ys, &packet);
    for (int i = 0; i < RayPacket::kSize; ++i) {
      const Ray single = camera.ConstructRayThroughPixel(xs[i], ys[i]);
      const Ray lane = packet.ray(i);
      using Bits = std::array<uint32_t, 3>;
      ASSERT_EQ(std::bit_cast<Bits>(lane.dir), std::bit_cast<Bits>(single.dir))
          << "trial " << trial << " lane " << i;
      EXPECT_EQ(lane.origin, single.origin);
      EXPECT_EQ(lane.t_near, single.t_near);
      EXPECT_EQ(lane.t_far, single.t_far);
    }
  }
}

}  // namespace
}  // namespace tilecast
