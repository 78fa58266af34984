// Pinhole camera in render space: the eye sits at the origin (the world is rebased around it).
#pragma once

#include <glm/glm.hpp>

#include "worker/core/embree_accelerator.h"
#include "worker/core/scene_desc.h"

namespace tilecast {

class Camera {
 public:
  Camera() = default;
  // `desc` must be valid (eye != look_at, up not parallel to the view, 0 < vfov < 180).
  Camera(const CameraDesc& desc, int width, int height);

  // The ray through image position (px, py) in pixel units: (0, 0) is the top-left corner of
  // the image, (width, height) the bottom-right; pixel (x, y) has its centre at (x+0.5, y+0.5).
  // The direction is normalised; the origin is the eye (render-space origin).
  Ray ConstructRayThroughPixel(float px, float py) const {  // Inline: once per camera sample.
    Ray ray;
    ray.origin = glm::vec3(0.0f);
    ray.dir = glm::normalize(top_left_ + px * right_ + py * down_);
    return ray;
  }

 private:
  glm::vec3 right_{1, 0, 0};      // Image-plane step per pixel to the right.
  glm::vec3 down_{0, -1, 0};      // Image-plane step per pixel downwards.
  glm::vec3 top_left_{0, 0, -1};  // Direction to the image's top-left corner.
};

}  // namespace tilecast
