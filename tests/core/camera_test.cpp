#include "worker/core/camera.h"

#include <gtest/gtest.h>

#include <cmath>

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

}  // namespace
}  // namespace tilecast
