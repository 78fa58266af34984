#include "worker/scene/mesh_validation.h"

#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"

namespace tilecast::scene_internal {

bool IsValidCoordinate(float value) {
  return std::isfinite(value) && std::abs(static_cast<double>(value)) <= kMaxVertexCoordinate;
}

size_t CountBadCoordinates(std::span<const glm::vec3> positions) {
  size_t bad = 0;
  for (const glm::vec3& position : positions) {
    for (int axis = 0; axis < 3; ++axis) bad += IsValidCoordinate(position[axis]) ? 0 : 1;
  }
  return bad;
}

absl::Status BadCoordinatesError(absl::string_view subject, size_t bad_count) {
  if (bad_count == 0) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(subject, ": ", bad_count,
                   bad_count == 1 ? " vertex coordinate is" : " vertex coordinates are",
                   " NaN, Inf or larger than 1e18"));
}

absl::Status CheckTriangleIndices(const MeshData& mesh, absl::string_view subject) {
  const uint64_t vertex_count = mesh.positions.size();
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (const uint32_t index : mesh.triangles[t]) {
      if (index >= vertex_count) {
        return absl::InvalidArgumentError(
            absl::StrCat(subject, ": triangle ", t, " uses vertex index ", index,
                         ", out of range for ", vertex_count, " vertices"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateMeshData(const MeshData& mesh, absl::string_view subject) {
  if (mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": has no triangles"));
  }
  if (absl::Status status = BadCoordinatesError(subject, CountBadCoordinates(mesh.positions));
      !status.ok()) {
    return status;
  }
  if (!mesh.normals.empty()) {
    if (mesh.normals.size() != mesh.positions.size()) {
      return absl::InvalidArgumentError(absl::StrCat(subject, ": has ", mesh.normals.size(),
                                                     " normals for ", mesh.positions.size(),
                                                     " vertices (need one per vertex, or none)"));
    }
    size_t bad_normals = 0;
    for (const glm::vec3& normal : mesh.normals) {
      const bool finite =
          std::isfinite(normal.x) && std::isfinite(normal.y) && std::isfinite(normal.z);
      // A zero normal would normalise to NaN in shading.
      bad_normals += finite && normal != glm::vec3(0.0f) ? 0 : 1;
    }
    if (bad_normals > 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(subject, ": ", bad_normals, bad_normals == 1 ? " normal is" : " normals are",
                       " NaN, Inf or zero"));
    }
  }
  if (absl::Status status = CheckTriangleIndices(mesh, subject); !status.ok()) return status;
  if (!mesh.triangle_materials.empty() && mesh.triangle_materials.size() != mesh.triangles.size()) {
    return absl::InternalError(absl::StrCat(subject, ": triangle material count mismatch"));
  }
  return absl::OkStatus();
}

std::string MeshSubject(absl::string_view mesh_name) {
  return absl::StrCat("mesh \"", mesh_name, "\"");
}

}  // namespace tilecast::scene_internal
