// Per-vertex normals generated from a mesh's triangles, for "normals": "smooth" and for mesh
// files that carry none (docs/scene-format.md, "Normals").
#pragma once

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "worker/core/scene_desc.h"

namespace tilecast::scene_internal {

// Faces meeting at a sharper angle than this keep a hard edge by default. 60 degrees keeps a
// box's 90-degree edges sharp and smooths the shipped cow but for a few sharp points: 10 of its
// 8,784 edges are sharper (45 above 45 degrees, 284 above 30, which would show as creases).
inline constexpr double kDefaultCreaseAngleDeg = 60.0;

// A copy of `mesh` with one normal per position, `mesh.normals` ignored. The normal at a
// triangle's corner is the average of the face normals of the triangles around that point whose
// normals are at most `crease_angle_deg` (in [0, 180]) from the corner's own triangle, each
// weighted by its angle at the point, so that how a surface happens to be cut into triangles
// does not tilt the result. Vertices at equal positions count as one point, so that seams where
// a file splits vertices for its texture coordinates or materials do not show. A vertex whose
// corners get different normals (a crease runs through it) is split: the copy keeps every
// position in its place, appends the split-off copies, and keeps the triangles in order with
// their winding. Zero-area triangles take no part in the averages.
// Errors: INVALID_ARGUMENT, naming `subject`, when the split vertices would pass 32-bit indices.
absl::StatusOr<MeshData> WithSmoothNormals(const MeshData& mesh, double crease_angle_deg,
                                           absl::string_view subject);

}  // namespace tilecast::scene_internal
