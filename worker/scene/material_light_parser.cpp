// Materials and lights (docs/scene-format.md, "materials" and "lights").
#include <array>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "worker/scene/scene_parser.h"
#include "worker/scene/status_macros.h"

namespace tilecast::scene_internal {
namespace {

// Directions closer than this (as the sine of their angle) to parallel count as parallel.
constexpr double kParallelSine = 1e-6;

absl::Status CheckAtMostOne(const Rgb& color, const std::string& path) {
  for (int i = 0; i < 3; ++i) {
    if (color[i] > 1.0f) return InvalidAt(path, "components must be in [0, 1]");
  }
  return absl::OkStatus();
}

absl::StatusOr<glm::dvec3> ReadDirection(const ObjectReader& light, absl::string_view key) {
  glm::dvec3 direction;
  SCENE_RETURN_IF_ERROR(light.GetVec3(key, Presence::kRequired, &direction));
  const double length = glm::length(direction);
  if (!(length > 0.0) || !std::isfinite(length)) {
    return InvalidAt(light.PathOf(key), "must not be zero-length");
  }
  return direction / length;
}

constexpr std::array<absl::string_view, 4> kLightTypes = {"point", "directional", "spot", "area"};

}  // namespace

absl::StatusOr<MaterialDesc> ParseMaterial(const Json& value, const std::string& path,
                                           const std::string& name) {
  SCENE_ASSIGN_OR_RETURN(const ObjectReader material,
                         ObjectReader::Open(value, path,
                                            {"ambient", "diffuse", "specular", "shininess",
                                             "reflectivity", "transparency", "ior", "emission"}));
  MaterialDesc out;
  out.name = name;
  SCENE_RETURN_IF_ERROR(material.GetColor("ambient", Presence::kOptional, &out.ambient));
  SCENE_RETURN_IF_ERROR(material.GetColor("diffuse", Presence::kOptional, &out.diffuse));
  SCENE_RETURN_IF_ERROR(material.GetColor("specular", Presence::kOptional, &out.specular));
  SCENE_RETURN_IF_ERROR(material.GetColor("emission", Presence::kOptional, &out.emission));
  SCENE_RETURN_IF_ERROR(material.GetColor("reflectivity", Presence::kOptional, &out.reflectivity));
  SCENE_RETURN_IF_ERROR(CheckAtMostOne(out.reflectivity, material.PathOf("reflectivity")));
  SCENE_RETURN_IF_ERROR(material.GetColor("transparency", Presence::kOptional, &out.transparency));
  SCENE_RETURN_IF_ERROR(CheckAtMostOne(out.transparency, material.PathOf("transparency")));
  SCENE_RETURN_IF_ERROR(material.GetFloat("shininess", Presence::kOptional, &out.shininess));
  if (out.shininess < 0.0f) return InvalidAt(material.PathOf("shininess"), "must be >= 0");
  SCENE_RETURN_IF_ERROR(material.GetFloat("ior", Presence::kOptional, &out.ior));
  if (!(out.ior > 0.0f)) return InvalidAt(material.PathOf("ior"), "must be > 0");
  return out;
}

absl::StatusOr<LightDesc> ParseLight(const Json& value, const std::string& path) {
  absl::StatusOr<std::string> type_or = ReadTypeField(value, path);
  if (!type_or.ok()) return type_or.status();
  const std::string& type = *type_or;

  LightDesc light;
  std::vector<absl::string_view> keys = {"type", "name", "color", "intensity", "casts_shadows"};
  if (type == "point") {
    light.type = LightType::kPoint;
    keys.insert(keys.end(), {"position"});
  } else if (type == "directional") {
    light.type = LightType::kDirectional;
    keys.insert(keys.end(), {"direction"});
  } else if (type == "spot") {
    light.type = LightType::kSpot;
    keys.insert(keys.end(), {"position", "direction", "inner_angle_deg", "outer_angle_deg"});
  } else if (type == "area") {
    light.type = LightType::kArea;
    keys.insert(keys.end(), {"corner", "edge_u", "edge_v", "samples"});
  } else {
    return InvalidAt(
        FieldPath(path, "type"),
        UnknownNameMessage(absl::StrCat("unknown light type \"", type, "\""), type, kLightTypes));
  }
  SCENE_ASSIGN_OR_RETURN(const ObjectReader reader, ObjectReader::Open(value, path, keys));
  std::string unused_name;
  SCENE_RETURN_IF_ERROR(reader.GetString("name", Presence::kOptional, &unused_name));
  SCENE_RETURN_IF_ERROR(reader.GetColor("color", Presence::kOptional, &light.color));
  SCENE_RETURN_IF_ERROR(reader.GetFloat("intensity", Presence::kOptional, &light.intensity));
  if (light.intensity < 0.0f) return InvalidAt(reader.PathOf("intensity"), "must be >= 0");
  SCENE_RETURN_IF_ERROR(reader.GetBool("casts_shadows", Presence::kOptional, &light.casts_shadows));

  switch (light.type) {
    case LightType::kPoint:
      SCENE_RETURN_IF_ERROR(reader.GetVec3("position", Presence::kRequired, &light.position));
      break;
    case LightType::kDirectional: {
      SCENE_ASSIGN_OR_RETURN(light.direction, ReadDirection(reader, "direction"));
      break;
    }
    case LightType::kSpot: {
      SCENE_RETURN_IF_ERROR(reader.GetVec3("position", Presence::kRequired, &light.position));
      SCENE_ASSIGN_OR_RETURN(light.direction, ReadDirection(reader, "direction"));
      SCENE_RETURN_IF_ERROR(
          reader.GetNumber("inner_angle_deg", Presence::kOptional, &light.inner_angle_deg));
      SCENE_RETURN_IF_ERROR(
          reader.GetNumber("outer_angle_deg", Presence::kOptional, &light.outer_angle_deg));
      if (!(light.outer_angle_deg > 0.0 && light.outer_angle_deg < 90.0)) {
        return InvalidAt(reader.PathOf("outer_angle_deg"),
                         absl::StrCat("must be in (0, 90) degrees, got ", light.outer_angle_deg));
      }
      if (light.inner_angle_deg < 0.0) {
        return InvalidAt(reader.PathOf("inner_angle_deg"), "must be >= 0");
      }
      if (light.inner_angle_deg > light.outer_angle_deg) {
        return InvalidAt(reader.PathOf("inner_angle_deg"),
                         absl::StrCat("must be <= outer_angle_deg (", light.outer_angle_deg,
                                      "), got ", light.inner_angle_deg));
      }
      break;
    }
    case LightType::kArea: {
      SCENE_RETURN_IF_ERROR(reader.GetVec3("corner", Presence::kRequired, &light.position));
      SCENE_RETURN_IF_ERROR(reader.GetVec3("edge_u", Presence::kRequired, &light.edge_u));
      SCENE_RETURN_IF_ERROR(reader.GetVec3("edge_v", Presence::kRequired, &light.edge_v));
      SCENE_RETURN_IF_ERROR(
          reader.GetInt("samples", Presence::kOptional, 1, kMaxAreaLightSamples, &light.samples));
      const double length_u = glm::length(light.edge_u);
      const double length_v = glm::length(light.edge_v);
      if (!(length_u > 0.0) || !std::isfinite(length_u)) {
        return InvalidAt(reader.PathOf("edge_u"), "must not be zero-length");
      }
      if (!(length_v > 0.0) || !std::isfinite(length_v)) {
        return InvalidAt(reader.PathOf("edge_v"), "must not be zero-length");
      }
      const double sine = glm::length(glm::cross(light.edge_u / length_u, light.edge_v / length_v));
      if (!(sine > kParallelSine)) {
        return InvalidAt(reader.PathOf("edge_v"),
                         "must not be parallel to edge_u (the rectangle would have no area)");
      }
      break;
    }
  }
  return light;
}

}  // namespace tilecast::scene_internal
