// The "transform" field of objects and groups (docs/scene-format.md, "Transforms").
#pragma once

#include <glm/glm.hpp>
#include <optional>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "worker/scene/json_fields.h"

namespace tilecast::scene_internal {

// Parses {translate, rotate: {axis, degrees}, scale}, composed as T * R * S whatever the key
// order, or {matrix: 16 numbers, row-major}. Only invertible affine transforms are accepted.
absl::StatusOr<glm::dmat4> ParseTransform(const Json& value, absl::string_view path);

// If the linear part of `transform` is a rotation (or reflection) times a uniform scale, returns
// that scale (> 0); otherwise (non-uniform scale, shear) nullopt. Used to place spheres.
std::optional<double> UniformScaleOf(const glm::dmat4& transform);

// True when every element is finite.
bool IsFinite(const glm::dmat4& matrix);

}  // namespace tilecast::scene_internal
