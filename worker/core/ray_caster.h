// The ray-casting loop of COS 426 / Heckbert: ConstructRayThroughPixel, FindIntersection,
// GetColor, with Whitted shading (ambient, Lambert, Blinn-Phong, shadows, mirror reflection,
// refraction with Fresnel and total internal reflection, soft shadows from area lights).
#pragma once

#include "worker/core/camera.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/core/sampling.h"

namespace tilecast {

class RayCaster {
 public:
  RayCaster(const RenderScene& scene, const RenderSettings& settings, RenderStats* stats);

  // Colour of camera sample `sample_index` of pixel (x, y): a pure function of its arguments,
  // the scene and the settings.
  Rgb SamplePixel(int x, int y, int sample_index) const;

  // Radiance arriving along `ray`; `depth` counts the bounces so far.
  Rgb GetColor(const Ray& ray, int depth, bool coherent, SampleStream& random) const;

  bool FindIntersection(const Ray& ray, bool coherent, SurfacePoint* surface) const;

 private:
  Rgb DirectLight(const SurfacePoint& surface, const MaterialDesc& material,
                  const glm::vec3& normal, const glm::vec3& to_eye, SampleStream& random) const;
  // Casts a shadow ray from the surface along unit direction `to_light`, up to the light's
  // position if it has one (nullptr: a directional light at infinity).
  bool Visible(const SurfacePoint& surface, const glm::vec3& to_light,
               const glm::vec3* light_position) const;

  const RenderScene& scene_;
  const RenderSettings& settings_;
  RenderStats* stats_;
  Camera camera_;
  int max_depth_;
};

}  // namespace tilecast
