// Texture evaluation with a footprint. A hit records where it is in the texture's cells
// (TextureSite, filled by RenderScene::Surface); the ray caster then evaluates the texture over
// the footprint of the ray's cone there (ray cones: Akenine-Moeller et al., "Texture Level of
// Detail Strategies for Real-Time Ray Tracing", Ray Tracing Gems ch. 20). A procedural checker
// needs no mip maps: its box-filtered value over a footprint has a closed form.
#pragma once

#include <glm/glm.hpp>

#include "worker/core/scene_desc.h"

namespace tilecast {

struct TextureSite {
  TextureSite() : checker(nullptr), image(nullptr), axes(2), cells(0.0), cells_per_length(0.0) {}
  // A site about to be written (RenderScene::Surface writes both pointers, and the rest when
  // one is set): nothing is initialised (SurfacePoint::ForOverwrite says why).
  struct ForOverwrite {};
  explicit TextureSite(ForOverwrite) {}

  // At most one is set; both nullptr: the material has no texture.
  const CheckerTexture* checker;
  const ImageTexture* image;
  int axes;  // 2: (u, v); 3: object space.
  // Position in units of cells (the lattice's own); images: (s, t) in image widths.
  glm::dvec3 cells;
  // How many cells one unit of render-space length on the surface spans, per axis: turns a
  // footprint width into a width in cells. Zero where it is unknown (degenerate triangles).
  glm::dvec3 cells_per_length;
};

// The checker's reflectance at `site`, box-filtered over a square footprint `footprint` units of
// render-space length wide (0: point sampled, exactly the cell's colour).
Rgb EvaluateChecker(const TextureSite& site, double footprint);

// The image's reflectance at `site` (site.image set), averaged over a square footprint
// `footprint` units of render-space length wide, times the texture's factor.
inline Rgb EvaluateImage(const TextureSite& site, const ImageTextureSampler& images,
                         double footprint) {
  return site.image->factor * images.Sample(site.image->prepared_index, site.cells.x, site.cells.y,
                                            footprint * site.cells_per_length.x,
                                            footprint * site.cells_per_length.y);
}

// The footprint of a cone of width `width` at a surface seen at `cos_view` (|n.d|) from the ray:
// the cone's cross-section stretches by 1 / cos over the surface. Capped so that grazing hits
// average the texture rather than divide by ~0.
inline double ConeFootprint(double width, double cos_view) {
  return width / std::max(std::abs(cos_view), 1e-3);
}

}  // namespace tilecast
