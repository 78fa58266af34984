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

  static constexpr int kPacketSize = EmbreeAccelerator::kPacketSize;

  // Colours of camera sample `sample_index` of the pixels (block_x + i, y), i in
  // [lane_begin, lane_end), written to colors[i]. block_x must be a multiple of kPacketSize:
  // camera rays travel in packets of kPacketSize horizontally adjacent pixels aligned to the
  // image, so each pixel's rays are always traced with the same companions and its colour is a
  // pure function of (scene, settings, pixel, sample), whatever the tile size.
  void SamplePixelPacket(int block_x, int y, int sample_index, int lane_begin, int lane_end,
                         Rgb (&colors)[kPacketSize]) const;

  // Radiance arriving along `ray`; `depth` counts the bounces so far.
  Rgb GetColor(const Ray& ray, int depth, bool coherent, SampleStream& random) const;

  bool FindIntersection(const Ray& ray, bool coherent, SurfacePoint* surface) const;

 private:
  // Colour leaving `surface` back along `ray`.
  Rgb Shade(const Ray& ray, const SurfacePoint& surface, int depth, SampleStream& random) const;
  // Radiance along a reflection or refraction ray leaving `surface` in direction `dir`.
  Rgb TraceSecondary(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                     const glm::vec3& dir, int depth, SampleStream& random) const;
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
