#include "worker/scene/transform_parser.h"

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

#include "absl/strings/str_cat.h"
#include "worker/scene/status_macros.h"

namespace tilecast::scene_internal {
namespace {

// A 3x3 part whose determinant is this small relative to its column lengths flattens space (up
// to rounding): nothing sensible can be rendered through it, and its inverse blows up.
constexpr double kSingularRelativeDeterminant = 1e-12;
// Spheres stay spheres when the columns are orthogonal and of equal length to this tolerance;
// it accepts rotations typed with 6-7 significant digits.
constexpr double kUniformScaleTolerance = 1e-5;

bool IsSingular(const glm::dmat3& linear) {
  const double column_lengths =
      glm::length(linear[0]) * glm::length(linear[1]) * glm::length(linear[2]);
  return !(column_lengths > 0.0) ||
         !(std::abs(glm::determinant(linear)) > kSingularRelativeDeterminant * column_lengths);
}

absl::StatusOr<glm::dmat4> ParseMatrix(const Json& value, absl::string_view path) {
  if (!value.is_array() || value.size() != 16) {
    return InvalidAt(path, "must be an array of 16 numbers (a 4x4 matrix, row-major)");
  }
  glm::dmat4 matrix;
  for (int row = 0; row < 4; ++row) {
    for (int column = 0; column < 4; ++column) {
      const size_t index = static_cast<size_t>(row * 4 + column);
      SCENE_ASSIGN_OR_RETURN(matrix[column][row],
                             ReadNumber(value[index], ElementPath(path, index)));
    }
  }
  if (matrix[0][3] != 0.0 || matrix[1][3] != 0.0 || matrix[2][3] != 0.0 || matrix[3][3] != 1.0) {
    return InvalidAt(path, "the last row must be 0, 0, 0, 1 (only affine transforms are allowed)");
  }
  if (IsSingular(glm::dmat3(matrix))) {
    return InvalidAt(path,
                     "the matrix is singular (it flattens the object); it must be invertible");
  }
  return matrix;
}

absl::StatusOr<glm::dmat4> ParseRotation(const Json& value, absl::string_view path) {
  SCENE_ASSIGN_OR_RETURN(const ObjectReader rotate,
                         ObjectReader::Open(value, std::string(path), {"axis", "degrees"}));
  glm::dvec3 axis;
  double degrees = 0.0;
  SCENE_RETURN_IF_ERROR(rotate.GetVec3("axis", Presence::kRequired, &axis));
  SCENE_RETURN_IF_ERROR(rotate.GetNumber("degrees", Presence::kRequired, &degrees));
  const double axis_length = glm::length(axis);
  if (!(axis_length > 0.0) || !std::isfinite(axis_length)) {
    return InvalidAt(rotate.PathOf("axis"), "must not be zero-length");
  }
  return glm::rotate(glm::dmat4(1.0), glm::radians(degrees), axis / axis_length);
}

absl::StatusOr<glm::dvec3> ParseScale(const Json& value, absl::string_view path) {
  glm::dvec3 scale;
  if (value.is_number()) {
    SCENE_ASSIGN_OR_RETURN(const double uniform, ReadNumber(value, path));
    scale = glm::dvec3(uniform);
  } else if (value.is_array()) {
    SCENE_ASSIGN_OR_RETURN(scale, ReadVec3(value, path));
  } else {
    return InvalidAt(
        path, absl::StrCat("must be a number or an array of 3 numbers, not ", JsonTypeName(value)));
  }
  if (scale.x == 0.0 || scale.y == 0.0 || scale.z == 0.0) {
    return InvalidAt(path, "must not be zero (the transform would be singular)");
  }
  return scale;
}

}  // namespace

absl::StatusOr<glm::dmat4> ParseTransform(const Json& value, absl::string_view path) {
  SCENE_ASSIGN_OR_RETURN(
      const ObjectReader transform,
      ObjectReader::Open(value, std::string(path), {"translate", "rotate", "scale", "matrix"}));
  if (const Json* matrix = transform.Find("matrix")) {
    if (transform.Has("translate") || transform.Has("rotate") || transform.Has("scale")) {
      return InvalidAt(transform.PathOf("matrix"),
                       "give either matrix or translate/rotate/scale, not both");
    }
    return ParseMatrix(*matrix, transform.PathOf("matrix"));
  }
  glm::dvec3 translate(0.0);
  SCENE_RETURN_IF_ERROR(transform.GetVec3("translate", Presence::kOptional, &translate));
  glm::dmat4 rotation(1.0);
  if (const Json* rotate = transform.Find("rotate")) {
    SCENE_ASSIGN_OR_RETURN(rotation, ParseRotation(*rotate, transform.PathOf("rotate")));
  }
  glm::dvec3 scale(1.0);
  if (const Json* scale_value = transform.Find("scale")) {
    SCENE_ASSIGN_OR_RETURN(scale, ParseScale(*scale_value, transform.PathOf("scale")));
  }
  const glm::dmat4 composed =
      glm::translate(glm::dmat4(1.0), translate) * rotation * glm::scale(glm::dmat4(1.0), scale);
  if (!IsFinite(composed) || IsSingular(glm::dmat3(composed))) {
    return InvalidAt(path, "the transform overflows or is singular");
  }
  return composed;
}

std::optional<double> UniformScaleOf(const glm::dmat4& transform) {
  const glm::dmat3 linear(transform);
  const double mean_squared_scale =
      (glm::dot(linear[0], linear[0]) + glm::dot(linear[1], linear[1]) +
       glm::dot(linear[2], linear[2])) /
      3.0;
  if (!(mean_squared_scale > 0.0) || !std::isfinite(mean_squared_scale)) return std::nullopt;
  // For a uniform scale s times an orthogonal matrix, L^T L = s^2 I.
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double expected = i == j ? mean_squared_scale : 0.0;
      if (std::abs(glm::dot(linear[i], linear[j]) - expected) >
          kUniformScaleTolerance * mean_squared_scale) {
        return std::nullopt;
      }
    }
  }
  return std::sqrt(mean_squared_scale);
}

bool IsFinite(const glm::dmat4& matrix) {
  for (int column = 0; column < 4; ++column) {
    for (int row = 0; row < 4; ++row) {
      if (!std::isfinite(matrix[column][row])) return false;
    }
  }
  return true;
}

}  // namespace tilecast::scene_internal
