// The ray-casting loop of COS 426 / Heckbert: ConstructRayThroughPixel, FindIntersection,
// GetColor, with Whitted shading (ambient, Lambert, Blinn-Phong, shadows, mirror reflection,
// refraction with Fresnel and total internal reflection, soft shadows from area lights).
#pragma once

#include "worker/core/camera.h"
#include "worker/core/filter_sampler.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/core/sampling.h"

namespace tilecast {

// A ray's cone (ray cones, Ray Tracing Gems ch. 20): its width at the ray's origin and how
// fast it widens per unit of distance, in radians. The footprint it makes on a textured
// surface is the area the texture is averaged over. Zero: point sampling.
struct RayCone {
  float width = 0.0f;
  float spread = 0.0f;
};

class RayCaster {
 public:
  RayCaster(const RenderScene& scene, const RenderSettings& settings, RenderStats* stats);

  static constexpr int kPacketSize = EmbreeAccelerator::kPacketSize;

  // One camera sample of each pixel of a packet (lanes i: pixels (block_x + i, y)).
  struct PacketSamples {
    Rgb colors[kPacketSize];
    // Filter importance sampling: the sample's weight, +1 or -1 in a negative lobe. Otherwise 1.
    float weights[kPacketSize];
    float x[kPacketSize];  // Where the sample lies on the image plane, in pixels.
    float y[kPacketSize];
  };

  // Camera sample `sample_index` of the pixels (block_x + i, y), i in [lane_begin, lane_end).
  // block_x must be a multiple of kPacketSize: camera rays travel in packets of kPacketSize
  // horizontally adjacent pixels aligned to the image, and the lanes a packet traces depend only
  // on the image (pixels in it, or in the splatting border around it), so each pixel's rays are
  // always traced with the same companions and its colour is a pure function of (scene,
  // settings, pixel, sample), whatever the tile size.
  void SamplePixelPacket(int block_x, int y, int sample_index, int lane_begin, int lane_end,
                         PacketSamples& out) const;
  // The same for a block of kPacketSize x kPacketSize pixels, rows block_y + r, aligned to the
  // image as packets are (block_y a multiple of kPacketSize too): its 64 camera rays go to Embree
  // as one coherent stream, whose traversal shares nodes across the block's rows (a fifth less
  // time in Embree per ray than 8 separate packets, on the bunny). Rows [row_begin, row_end) and
  // lanes [lane_begin, lane_end) are shaded into out[row]; the block always traces all its rays in
  // the image, so a pixel's companions, and its colour, still depend only on the image.
  void SamplePixelBlock(int block_x, int block_y, int sample_index, int row_begin, int row_end,
                        int lane_begin, int lane_end, PacketSamples (&out)[kPacketSize]) const;

  const FilterSampler& filter() const { return filter_; }
  // Pixels traced around each tile and the image when splatting (TracedBorder), else 0.
  int splat_border() const { return splat_border_; }

  // Radiance arriving along `ray`; `depth` counts the bounces so far. `origin`: the ray leaves
  // a sphere from there (EmbreeAccelerator::Intersect). `weight`: the ray's weight in its pixel
  // (1 for a camera ray), which RenderSettings::min_ray_weight compares its children's with.
  Rgb GetColor(const Ray& ray, int depth, bool coherent, SampleStream& random,
               const SphereOrigin* origin = nullptr, RayCone cone = {},
               const Rgb& weight = Rgb(1.0f)) const;

  bool FindIntersection(const Ray& ray, bool coherent, SurfacePoint* surface,
                        const SphereOrigin* origin = nullptr) const;

 private:
  // What a surface gives off before any light reaches it: its emission and the ambient term.
  Rgb EmittedAndAmbient(const MaterialDesc& material) const {
    return material.emission + scene_.ambient() * material.ambient;
  }
  // A packet's camera rays (row y) and which lanes trace; out's weights and positions.
  void PrepareCameraPacket(int block_x, int y, int sample_index, PacketSamples& out,
                           RayPacket* rays, bool (&active)[kPacketSize]) const;
  // out.colors of lanes [lane_begin, lane_end) from the packet's hits.
  void ShadeCameraPacket(int block_x, int y, int sample_index, int lane_begin, int lane_end,
                         const RayPacket& rays, const EmbreeAccelerator::PacketHits& hits,
                         PacketSamples& out) const;
  // Colour leaving `surface` back along `ray`.
  Rgb Shade(const Ray& ray, const SurfacePoint& surface, int depth, const Rgb& weight,
            SampleStream& random, RayCone cone) const;
  // Radiance along a reflection or refraction ray leaving `surface` in direction `dir`.
  Rgb TraceSecondary(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                     const glm::vec3& dir, int depth, const Rgb& weight, SampleStream& random,
                     RayCone cone) const;
  // `facing_geometric`: the surface's geometric normal turned to the side the ray came from.
  Rgb DirectLight(const SurfacePoint& surface, const glm::vec3& facing_geometric,
                  const MaterialDesc& material, const Rgb& diffuse, const glm::vec3& normal,
                  const glm::vec3& to_eye, SampleStream& random) const;
  // Casts a shadow ray from the surface along unit direction `to_light`, up to the light's
  // position if it has one (nullptr: a directional light at infinity), given in float and in
  // double (the one a sphere's surface point aims at).
  bool Visible(const SurfacePoint& surface, const glm::vec3& facing_geometric,
               const glm::vec3& to_light, const glm::vec3* light_position,
               const glm::dvec3* exact_light_position) const;

  const RenderScene& scene_;
  const RenderSettings& settings_;
  RenderStats* stats_;
  Camera camera_;
  bool importance_sample_filter_;  // Offsets drawn from the filter (FilterEstimator).
  FilterSampler filter_;           // The job's filter if importance sampled, else the box.
  int splat_border_;               // Pixels traced around the image: TracedBorder.
  float pixel_spread_;             // 0 unless the scene has textures and filters them by cones.
  int max_depth_;
  // False when nothing in shading reads where or how a ray hit: no lights and no bounces (a
  // texture changes only the diffuse reflectance, which only lights read). A camera ray's colour
  // is then its material's EmittedAndAmbient, and its hit point and normals are never
  // reconstructed.
  bool shading_reads_surface_;
};

}  // namespace tilecast
