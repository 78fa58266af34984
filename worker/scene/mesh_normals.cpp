#include "worker/scene/mesh_normals.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"

namespace tilecast::scene_internal {
namespace {

constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();

// Point id per vertex, equal positions sharing one. Sorting rather than hashing: -0 and +0
// compare equal, as they must, and the ids do not depend on a hash function.
std::vector<uint32_t> WeldPositions(const std::vector<glm::vec3>& positions, uint32_t* count) {
  std::vector<uint32_t> order(positions.size());
  std::iota(order.begin(), order.end(), 0u);
  const auto less = [&positions](uint32_t a, uint32_t b) {
    const glm::vec3& p = positions[a];
    const glm::vec3& q = positions[b];
    if (p.x != q.x) return p.x < q.x;
    if (p.y != q.y) return p.y < q.y;
    return p.z < q.z;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<uint32_t> point(positions.size());
  uint32_t next = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    if (i > 0 && less(order[i - 1], order[i])) ++next;
    point[order[i]] = next;
  }
  *count = positions.empty() ? 0 : next + 1;
  return point;
}

// The angle at corner `corner` of a triangle; atan2 stays accurate for slivers, where acos of a
// dot product near 1 does not.
double CornerAngle(const std::array<glm::dvec3, 3>& p, int corner) {
  const glm::dvec3 a = p[(corner + 1) % 3] - p[corner];
  const glm::dvec3 b = p[(corner + 2) % 3] - p[corner];
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b));
}

}  // namespace

absl::StatusOr<MeshData> WithSmoothNormals(const MeshData& mesh, double crease_angle_deg,
                                           absl::string_view subject) {
  const size_t triangle_count = mesh.triangles.size();
  uint32_t point_count = 0;
  const std::vector<uint32_t> point_of = WeldPositions(mesh.positions, &point_count);

  // Unit face normals (zero for zero-area triangles) and corner angles, in double: float cross
  // products of small, distant triangles lose most of their digits.
  std::vector<glm::dvec3> face_normal(triangle_count);
  std::vector<std::array<double, 3>> corner_angle(triangle_count);
  for (size_t t = 0; t < triangle_count; ++t) {
    const std::array<uint32_t, 3>& tri = mesh.triangles[t];
    const std::array<glm::dvec3, 3> p = {glm::dvec3(mesh.positions[tri[0]]),
                                         glm::dvec3(mesh.positions[tri[1]]),
                                         glm::dvec3(mesh.positions[tri[2]])};
    const glm::dvec3 cross = glm::cross(p[1] - p[0], p[2] - p[0]);
    const double length = glm::length(cross);
    face_normal[t] = length > 0.0 && std::isfinite(length) ? cross / length : glm::dvec3(0.0);
    for (int corner = 0; corner < 3; ++corner) corner_angle[t][corner] = CornerAngle(p, corner);
  }

  // The corners at each point, as (triangle, corner) packed into one index: 3 * t + corner.
  std::vector<size_t> first(size_t(point_count) + 1, 0);
  for (const std::array<uint32_t, 3>& tri : mesh.triangles) {
    for (const uint32_t v : tri) ++first[point_of[v] + 1];
  }
  std::partial_sum(first.begin(), first.end(), first.begin());
  std::vector<uint64_t> corners_at(first.back());
  {
    std::vector<size_t> fill(first.begin(), first.end() - 1);
    for (size_t t = 0; t < triangle_count; ++t) {
      for (int corner = 0; corner < 3; ++corner) {
        corners_at[fill[point_of[mesh.triangles[t][corner]]]++] = 3 * uint64_t(t) + corner;
      }
    }
  }

  // A little slack, so that coplanar faces whose normals differ by rounding still count as
  // within a crease angle of 0, and opposite ones as within 180.
  const double min_cosine = std::cos(crease_angle_deg * (std::numbers::pi / 180.0)) - 1e-9;

  MeshData out;
  out.name = mesh.name;
  out.positions = mesh.positions;
  out.uvs = mesh.uvs;  // A split copy of a vertex keeps its uv.
  out.triangles = mesh.triangles;
  out.triangle_materials = mesh.triangle_materials;
  // A vertex no triangle uses still needs a valid normal; it is never shaded.
  out.normals.assign(mesh.positions.size(), glm::vec3(0.0f, 0.0f, 1.0f));
  std::vector<bool> assigned(mesh.positions.size(), false);
  // The copies of a vertex form a chain: original -> first split copy -> ...
  std::vector<uint32_t> next_copy(mesh.positions.size(), kNone);

  for (size_t t = 0; t < triangle_count; ++t) {
    const glm::dvec3& own = face_normal[t];
    const bool own_valid = own != glm::dvec3(0.0);
    for (int corner = 0; corner < 3; ++corner) {
      const uint32_t vertex = mesh.triangles[t][corner];
      const uint32_t point = point_of[vertex];
      // Summed in the same order for every corner at the point, so corners that select the
      // same faces get bit-identical normals and share a vertex.
      glm::dvec3 sum(0.0);
      for (size_t i = first[point]; i < first[point + 1]; ++i) {
        const size_t f = size_t(corners_at[i] / 3);
        const glm::dvec3& normal = face_normal[f];
        if (normal == glm::dvec3(0.0)) continue;
        // A zero-area triangle has no side of its own: it takes the point's unrestricted average.
        if (own_valid && glm::dot(normal, own) < min_cosine) continue;
        sum += corner_angle[f][corners_at[i] % 3] * normal;
      }
      const double length = glm::length(sum);
      glm::vec3 normal(0.0f, 0.0f, 1.0f);
      if (length > 0.0 && std::isfinite(length)) {
        normal = glm::vec3(sum / length);
      } else if (own_valid) {
        normal = glm::vec3(own);
      }
      if (!assigned[vertex]) {
        assigned[vertex] = true;
        out.normals[vertex] = normal;
        continue;
      }
      uint32_t copy = vertex;
      while (out.normals[copy] != normal && next_copy[copy] != kNone) copy = next_copy[copy];
      if (out.normals[copy] != normal) {
        if (out.positions.size() >= kNone) {
          return absl::InvalidArgumentError(absl::StrCat(
              subject, ": splitting vertices at creases gives more than 32-bit indices allow"));
        }
        const uint32_t split = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(mesh.positions[vertex]);
        if (!mesh.uvs.empty()) out.uvs.push_back(mesh.uvs[vertex]);
        out.normals.push_back(normal);
        next_copy.push_back(kNone);
        next_copy[copy] = split;
        copy = split;
      }
      out.triangles[t][corner] = copy;
    }
  }
  return out;
}

}  // namespace tilecast::scene_internal
