// Materials and lights (docs/scene-format.md, "materials" and "lights").
#include <array>
#include <cmath>
#include <filesystem>
#include <system_error>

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

// "diffuse_texture": {"type": "image", "file": "wood.png", "color_space": "srgb" | "linear",
//                     "wrap": "repeat" | "clamp" | "mirror", "scale": 1, "factor": colour}.
absl::StatusOr<ImageTexture> ParseImageTexture(const Json& value, const std::string& path,
                                               const std::filesystem::path& root) {
  SCENE_ASSIGN_OR_RETURN(
      const ObjectReader texture,
      ObjectReader::Open(value, path, {"type", "file", "color_space", "wrap", "scale", "factor"}));
  ImageTexture out;
  std::string file;
  SCENE_RETURN_IF_ERROR(texture.GetString("file", Presence::kRequired, &file));
  const std::string file_path = texture.PathOf("file");
  if (file.empty()) return InvalidAt(file_path, "must not be empty");
  absl::StatusOr<ConfinedPath> confined = ResolveInsideRoot(root, {}, file);
  if (!confined.ok()) return InvalidAt(file_path, confined.status().message());
  std::error_code error;
  if (!std::filesystem::is_regular_file(confined->resolved, error)) {
    return absl::NotFoundError(absl::StrCat(file_path, ": \"", file,
                                            "\": file not found (resolved to ",
                                            confined->resolved.string(), ")"));
  }
  out.file = confined->resolved;
  out.name = absl::StrCat("\"", confined->lexical.generic_string(), "\"");
  std::string color_space = "srgb";
  SCENE_RETURN_IF_ERROR(texture.GetString("color_space", Presence::kOptional, &color_space));
  if (color_space == "srgb") {
    out.color_space = TextureColorSpace::kSrgb;
  } else if (color_space == "linear") {
    out.color_space = TextureColorSpace::kLinear;
  } else {
    return InvalidAt(texture.PathOf("color_space"),
                     absl::StrCat("unknown colour space \"", color_space,
                                  "\"; expected \"srgb\" or \"linear\""));
  }
  std::string wrap = "repeat";
  SCENE_RETURN_IF_ERROR(texture.GetString("wrap", Presence::kOptional, &wrap));
  if (wrap == "repeat") {
    out.wrap = TextureWrap::kRepeat;
  } else if (wrap == "clamp") {
    out.wrap = TextureWrap::kClamp;
  } else if (wrap == "mirror") {
    out.wrap = TextureWrap::kMirror;
  } else {
    return InvalidAt(
        texture.PathOf("wrap"),
        absl::StrCat("unknown wrap \"", wrap, "\"; expected \"repeat\", \"clamp\" or \"mirror\""));
  }
  SCENE_RETURN_IF_ERROR(texture.GetNumber("scale", Presence::kOptional, &out.scale));
  if (!(out.scale > 0.0 && out.scale <= 1e9)) {
    return InvalidAt(texture.PathOf("scale"), "must be in (0, 1e9] repeats per unit");
  }
  SCENE_RETURN_IF_ERROR(texture.GetColor("factor", Presence::kOptional, &out.factor));
  SCENE_RETURN_IF_ERROR(CheckAtMostOne(out.factor, texture.PathOf("factor")));
  return out;
}

// "diffuse_texture": {"type": "checker", "mapping": "uv" | "object", "scale": 8,
//                     "colors": [colour0, colour1]}, or an image (ParseImageTexture).
absl::Status ParseDiffuseTexture(const Json& value, const std::string& path,
                                 const std::filesystem::path& root, MaterialDesc* material) {
  // The type decides which keys are allowed, so it is looked at before the keys are checked.
  if (value.is_object()) {
    const auto type = value.find("type");
    if (type != value.end() && type->is_string()) {
      const std::string name = type->get<std::string>();
      if (name == "image") {
        SCENE_ASSIGN_OR_RETURN(material->diffuse_image, ParseImageTexture(value, path, root));
        return absl::OkStatus();
      }
      if (name != "checker") {
        return InvalidAt(
            FieldPath(path, "type"),
            absl::StrCat("unknown texture type \"", name, "\"; expected \"checker\" or \"image\""));
      }
    }
  }
  SCENE_ASSIGN_OR_RETURN(const ObjectReader texture,
                         ObjectReader::Open(value, path, {"type", "mapping", "scale", "colors"}));
  std::string type;
  SCENE_RETURN_IF_ERROR(texture.GetString("type", Presence::kRequired, &type));
  if (type != "checker") {
    return InvalidAt(texture.PathOf("type"), absl::StrCat("unknown texture type \"", type,
                                                          "\"; expected \"checker\" or \"image\""));
  }
  CheckerTexture out;
  std::string mapping = "uv";
  SCENE_RETURN_IF_ERROR(texture.GetString("mapping", Presence::kOptional, &mapping));
  if (mapping == "uv") {
    out.mapping = TextureMapping::kUv;
  } else if (mapping == "object") {
    out.mapping = TextureMapping::kObject;
  } else {
    return InvalidAt(texture.PathOf("mapping"), absl::StrCat("unknown mapping \"", mapping,
                                                             "\"; expected \"uv\" or \"object\""));
  }
  SCENE_RETURN_IF_ERROR(texture.GetNumber("scale", Presence::kOptional, &out.scale));
  if (!(out.scale > 0.0 && out.scale <= 1e9)) {
    return InvalidAt(texture.PathOf("scale"), "must be in (0, 1e9] cells per unit");
  }
  if (const Json* colors = texture.Find("colors")) {
    const std::string colors_path = texture.PathOf("colors");
    if (!colors->is_array() || colors->size() != 2) {
      return InvalidAt(colors_path, "must be an array of two colours");
    }
    for (size_t i = 0; i < 2; ++i) {
      const std::string color_path = absl::StrCat(colors_path, "[", i, "]");
      SCENE_ASSIGN_OR_RETURN(const Rgb color, ReadColor((*colors)[i], color_path));
      SCENE_RETURN_IF_ERROR(CheckAtMostOne(color, color_path));  // Reflectances, like diffuse.
      (i == 0 ? out.color0 : out.color1) = color;
    }
  }
  material->diffuse_texture = out;
  return absl::OkStatus();
}

constexpr std::array<absl::string_view, 4> kLightTypes = {"point", "directional", "spot", "area"};

}  // namespace

absl::StatusOr<MaterialDesc> ParseMaterial(const Json& value, const std::string& path,
                                           const std::string& name,
                                           const std::filesystem::path& root) {
  SCENE_ASSIGN_OR_RETURN(
      const ObjectReader material,
      ObjectReader::Open(value, path,
                         {"ambient", "diffuse", "specular", "shininess", "reflectivity",
                          "transparency", "ior", "emission", "diffuse_texture"}));
  MaterialDesc out;
  out.name = name;
  SCENE_RETURN_IF_ERROR(material.GetColor("ambient", Presence::kOptional, &out.ambient));
  SCENE_RETURN_IF_ERROR(material.GetColor("diffuse", Presence::kOptional, &out.diffuse));
  // A reflectance (the BRDF is diffuse / pi): above 1 a surface reflects more than it receives.
  SCENE_RETURN_IF_ERROR(CheckAtMostOne(out.diffuse, material.PathOf("diffuse")));
  if (const Json* texture = material.Find("diffuse_texture")) {
    if (material.Has("diffuse")) {
      return InvalidAt(material.PathOf("diffuse_texture"),
                       "replaces \"diffuse\"; give one of them, not both");
    }
    SCENE_RETURN_IF_ERROR(
        ParseDiffuseTexture(*texture, material.PathOf("diffuse_texture"), root, &out));
  }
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
