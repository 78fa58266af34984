// Checks on triangle-mesh content shared by inline meshes and imported files
// (docs/notes numerics §5 items 11-12): Embree silently drops triangles with NaN, Inf or
// huge (> 1.844e18) coordinates, so the loader rejects them up front and says how many there are.
#pragma once

#include <cstddef>
#include <glm/glm.hpp>
#include <span>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "worker/core/scene_desc.h"

namespace tilecast::scene_internal {

// Largest accepted |coordinate|; Embree's own limit is about 1.844e18.
inline constexpr double kMaxVertexCoordinate = 1e18;

bool IsValidCoordinate(float value);

// Coordinates that are NaN, Inf or larger than kMaxVertexCoordinate in magnitude.
size_t CountBadCoordinates(std::span<const glm::vec3> positions);

// "<subject>: 3 vertex coordinates are NaN, Inf or larger than 1e18", where subject is
// `mesh "x.obj"` or an inline mesh's JSON path. OK when `bad_count` is 0.
absl::Status BadCoordinatesError(absl::string_view subject, size_t bad_count);

// "<subject>: triangle 7 uses vertex index 12, out of range for 10 vertices" for the first
// triangle with a corner past the mesh's vertices; OK when every index is in range.
absl::Status CheckTriangleIndices(const MeshData& mesh, absl::string_view subject);

// Positions, normals (finite, non-zero, one per position, or none), indices in range and at
// least one triangle. Zero-area triangles are allowed: the renderer copes with them.
absl::Status ValidateMeshData(const MeshData& mesh, absl::string_view subject);

// `mesh "x.obj"`: how messages about a mesh file start.
std::string MeshSubject(absl::string_view mesh_name);

}  // namespace tilecast::scene_internal
