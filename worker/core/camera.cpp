#include "worker/core/camera.h"

#include <cmath>

namespace tilecast {

Camera::Camera(const CameraDesc& desc, int width, int height) {
  // Basis in double, from the world-space description; only the result becomes float.
  const glm::dvec3 forward = glm::normalize(desc.look_at - desc.eye);
  const glm::dvec3 right = glm::normalize(glm::cross(forward, desc.up));
  const glm::dvec3 up = glm::cross(right, forward);
  const double half_height = std::tan(glm::radians(desc.vfov_deg) * 0.5);
  const double half_width = half_height * double(width) / double(height);
  right_ = glm::vec3(right * (2.0 * half_width / width));
  down_ = glm::vec3(-up * (2.0 * half_height / height));
  top_left_ = glm::vec3(forward - right * half_width + up * half_height);
}

}  // namespace tilecast
