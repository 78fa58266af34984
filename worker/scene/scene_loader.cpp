// The public entry points, and the scene's top-level settings (camera, image, render, accel).
#include "worker/scene/scene_loader.h"

#include <cmath>
#include <map>
#include <new>
#include <system_error>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "common/types/pixel_filter.h"
#include "worker/scene/json_text.h"
#include "worker/scene/scene_parser.h"
#include "worker/scene/status_macros.h"

namespace tilecast {
namespace {

using scene_internal::InvalidAt;
using scene_internal::Json;
using scene_internal::ObjectReader;
using scene_internal::Presence;

// A view direction and an up vector closer than this (sine of their angle) to parallel leave the
// camera's roll undefined.
constexpr double kParallelSine = 1e-6;

absl::Status ParseCamera(const Json& value, CameraDesc* camera) {
  SCENE_ASSIGN_OR_RETURN(const ObjectReader reader,
                         ObjectReader::Open(value, "camera", {"eye", "look_at", "up", "vfov_deg"}));
  SCENE_RETURN_IF_ERROR(reader.GetVec3("eye", Presence::kRequired, &camera->eye));
  SCENE_RETURN_IF_ERROR(reader.GetVec3("look_at", Presence::kRequired, &camera->look_at));
  SCENE_RETURN_IF_ERROR(reader.GetVec3("up", Presence::kOptional, &camera->up));
  SCENE_RETURN_IF_ERROR(reader.GetNumber("vfov_deg", Presence::kOptional, &camera->vfov_deg));
  if (!(camera->vfov_deg > 0.0 && camera->vfov_deg < 180.0)) {
    return InvalidAt(reader.PathOf("vfov_deg"),
                     absl::StrCat("must be in (0, 180) degrees, got ", camera->vfov_deg));
  }
  const glm::dvec3 view = camera->look_at - camera->eye;
  const double view_length = glm::length(view);
  if (!(view_length > 0.0)) return InvalidAt(reader.PathOf("look_at"), "must differ from eye");
  if (!std::isfinite(view_length)) {
    return InvalidAt(reader.PathOf("look_at"), "is too far from eye (the distance overflows)");
  }
  const double up_length = glm::length(camera->up);
  if (!(up_length > 0.0) || !std::isfinite(up_length)) {
    return InvalidAt(reader.PathOf("up"), "must not be zero-length");
  }
  if (!(glm::length(glm::cross(view / view_length, camera->up / up_length)) > kParallelSine)) {
    return InvalidAt(reader.PathOf("up"), "must not be parallel to the view direction");
  }
  return absl::OkStatus();
}

absl::Status ParseImage(const Json& value, RenderDefaults* defaults) {
  SCENE_ASSIGN_OR_RETURN(const ObjectReader reader,
                         ObjectReader::Open(value, "image", {"width", "height"}));
  SCENE_RETURN_IF_ERROR(reader.GetInt("width", Presence::kOptional, 1,
                                      scene_internal::kMaxImageSide, &defaults->width));
  return reader.GetInt("height", Presence::kOptional, 1, scene_internal::kMaxImageSide,
                       &defaults->height);
}

// The filter's type name, at `path` ("render.filter" for the short form, else its ".type").
absl::StatusOr<PixelFilterType> FilterTypeAt(const std::string& name, const std::string& path) {
  if (std::optional<PixelFilterType> type = PixelFilterFromName(name)) return *type;
  constexpr absl::string_view kNames[] = {"box", "tent", "gaussian", "mitchell", "lanczos"};
  return InvalidAt(path, scene_internal::UnknownNameMessage(
                             absl::StrCat("unknown filter \"", name, "\""), name, kNames));
}

// "filter": "mitchell" (the type's defaults) or {"type": ..., "radius": ..., and the type's own
// parameters: "sigma" for gaussian, "b" and "c" for mitchell}.
absl::Status ParseFilter(const Json& value, const std::string& path, PixelFilter* filter) {
  *filter = PixelFilter{};
  if (value.is_string()) {
    SCENE_ASSIGN_OR_RETURN(filter->type, FilterTypeAt(value.get<std::string>(), path));
  } else if (!value.is_object()) {
    return InvalidAt(
        path, absl::StrCat("must be a filter name (", PixelFilterNames(), ") or an object, not ",
                           scene_internal::JsonTypeName(value)));
  } else {
    // Every key of every type is allowed here, so that a misplaced one gets the message below
    // rather than "unknown key".
    SCENE_ASSIGN_OR_RETURN(const std::string type_name, scene_internal::ReadTypeField(value, path));
    SCENE_ASSIGN_OR_RETURN(const ObjectReader reader,
                           ObjectReader::Open(value, path, {"type", "radius", "sigma", "b", "c"}));
    SCENE_ASSIGN_OR_RETURN(filter->type, FilterTypeAt(type_name, reader.PathOf("type")));
    const bool gaussian = filter->type == PixelFilterType::kGaussian;
    const bool mitchell = filter->type == PixelFilterType::kMitchell;
    for (const auto& [key, allowed, owner] : {std::tuple{"sigma", gaussian, "gaussian"},
                                              {"b", mitchell, "mitchell"},
                                              {"c", mitchell, "mitchell"}}) {
      if (reader.Has(key) && !allowed) {
        return InvalidAt(reader.PathOf(key),
                         absl::StrCat("only for type \"", owner, "\", not \"", type_name, "\""));
      }
    }
    SCENE_RETURN_IF_ERROR(reader.GetNumber("radius", Presence::kOptional, &filter->radius));
    SCENE_RETURN_IF_ERROR(reader.GetNumber("sigma", Presence::kOptional, &filter->sigma));
    SCENE_RETURN_IF_ERROR(reader.GetNumber("b", Presence::kOptional, &filter->b));
    SCENE_RETURN_IF_ERROR(reader.GetNumber("c", Presence::kOptional, &filter->c));
  }
  // Ranges are the core's, so a scene accepts exactly what a job does. Its messages start at
  // "filter."; the scene's path is "render.filter.".
  if (absl::Status valid = ValidatePixelFilter(*filter); !valid.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("render.", valid.message()));
  }
  return absl::OkStatus();
}

absl::Status ParseRender(const Json& value, RenderDefaults* defaults) {
  SCENE_ASSIGN_OR_RETURN(
      const ObjectReader reader,
      ObjectReader::Open(value, "render", {"spp", "max_depth", "filter", "texture_filtering"}));
  SCENE_RETURN_IF_ERROR(
      reader.GetInt("spp", Presence::kOptional, 1, scene_internal::kMaxSpp, &defaults->spp));
  SCENE_RETURN_IF_ERROR(reader.GetInt("max_depth", Presence::kOptional, 0,
                                      scene_internal::kMaxDepth, &defaults->max_depth));
  std::string texture_filtering = "cone";
  SCENE_RETURN_IF_ERROR(
      reader.GetString("texture_filtering", Presence::kOptional, &texture_filtering));
  if (texture_filtering == "cone") {
    defaults->texture_filtering = TextureFiltering::kCone;
  } else if (texture_filtering == "point") {
    defaults->texture_filtering = TextureFiltering::kPoint;
  } else {
    return InvalidAt(
        reader.PathOf("texture_filtering"),
        absl::StrCat("unknown value \"", texture_filtering, "\"; expected \"cone\" or \"point\""));
  }
  if (const Json* filter = reader.Find("filter")) {
    return ParseFilter(*filter, reader.PathOf("filter"), &defaults->filter);
  }
  return absl::OkStatus();
}

absl::Status ParseAccel(const Json& value, AccelOptions* accel) {
  SCENE_ASSIGN_OR_RETURN(
      const ObjectReader reader,
      ObjectReader::Open(value, "accel", {"build_quality", "robust", "compact"}));
  if (reader.Has("build_quality")) {
    std::string quality;
    SCENE_RETURN_IF_ERROR(reader.GetString("build_quality", Presence::kRequired, &quality));
    if (quality == "low") {
      accel->build_quality = BuildQuality::kLow;
    } else if (quality == "medium") {
      accel->build_quality = BuildQuality::kMedium;
    } else if (quality == "high") {
      accel->build_quality = BuildQuality::kHigh;
    } else {
      constexpr absl::string_view kQualities[] = {"low", "medium", "high"};
      return InvalidAt(
          reader.PathOf("build_quality"),
          scene_internal::UnknownNameMessage(
              absl::StrCat("unknown build quality \"", quality, "\""), quality, kQualities));
    }
  }
  SCENE_RETURN_IF_ERROR(reader.GetBool("robust", Presence::kOptional, &accel->robust));
  return reader.GetBool("compact", Presence::kOptional, &accel->compact);
}

absl::Status ParseMaterials(const Json& value, const std::filesystem::path& base_dir,
                            SceneDesc* scene, std::map<std::string, uint32_t>* material_index) {
  if (!value.is_object()) {
    return InvalidAt("materials", absl::StrCat("must be an object mapping names to materials, not ",
                                               scene_internal::JsonTypeName(value)));
  }
  const std::filesystem::path root = scene_internal::CanonicalRoot(base_dir);
  for (const auto& [name, material] : value.items()) {
    const std::string path = scene_internal::FieldPath("materials", name);
    if (name.empty()) return InvalidAt(path, "material names must not be empty");
    // "file.obj:name" is how materials imported from mesh files are named.
    if (name.find(':') != std::string::npos) {
      return InvalidAt(path, "material names must not contain ':' (reserved for file materials)");
    }
    SCENE_ASSIGN_OR_RETURN(MaterialDesc parsed,
                           scene_internal::ParseMaterial(material, path, name, root));
    material_index->emplace(name, static_cast<uint32_t>(scene->materials.size()));
    scene->materials.push_back(std::move(parsed));
  }
  return absl::OkStatus();
}

absl::Status ParseLights(const Json& value, SceneDesc* scene) {
  if (!value.is_array()) {
    return InvalidAt("lights",
                     absl::StrCat("must be an array, not ", scene_internal::JsonTypeName(value)));
  }
  for (size_t i = 0; i < value.size(); ++i) {
    SCENE_ASSIGN_OR_RETURN(
        LightDesc light,
        scene_internal::ParseLight(value[i], scene_internal::ElementPath("lights", i)));
    scene->lights.push_back(light);
  }
  return absl::OkStatus();
}

absl::StatusOr<SceneDesc> ParseSceneJson(const Json& root, const std::filesystem::path& base_dir,
                                         scene_internal::MeshFiles mesh_files) {
  SCENE_ASSIGN_OR_RETURN(
      const ObjectReader reader,
      ObjectReader::Open(root, "",
                         {"$schema", "camera", "image", "render", "background", "ambient",
                          "materials", "lights", "objects", "accel"}));
  SceneDesc scene;
  std::string unused_schema;
  SCENE_RETURN_IF_ERROR(reader.GetString("$schema", Presence::kOptional, &unused_schema));
  SCENE_ASSIGN_OR_RETURN(const Json* camera, reader.Require("camera"));
  SCENE_RETURN_IF_ERROR(ParseCamera(*camera, &scene.camera));
  if (const Json* image = reader.Find("image")) {
    SCENE_RETURN_IF_ERROR(ParseImage(*image, &scene.defaults));
  }
  if (const Json* render = reader.Find("render")) {
    SCENE_RETURN_IF_ERROR(ParseRender(*render, &scene.defaults));
  }
  SCENE_RETURN_IF_ERROR(reader.GetColor("background", Presence::kOptional, &scene.background));
  SCENE_RETURN_IF_ERROR(reader.GetColor("ambient", Presence::kOptional, &scene.ambient));
  std::map<std::string, uint32_t> material_index;
  if (const Json* materials = reader.Find("materials")) {
    SCENE_RETURN_IF_ERROR(ParseMaterials(*materials, base_dir, &scene, &material_index));
  }
  if (const Json* lights = reader.Find("lights")) {
    SCENE_RETURN_IF_ERROR(ParseLights(*lights, &scene));
  }
  if (const Json* objects = reader.Find("objects")) {
    scene_internal::ObjectParser object_parser(base_dir, material_index, &scene, mesh_files);
    SCENE_RETURN_IF_ERROR(
        object_parser.ParseObjectList(*objects, "objects", glm::dmat4(1.0), /*depth=*/0));
    object_parser.Finish();
  }
  if (const Json* accel = reader.Find("accel")) {
    SCENE_RETURN_IF_ERROR(ParseAccel(*accel, &scene.accel));
  }
  return scene;
}

// The text of a scene whose mesh paths resolve relative to `base_dir`. The boundary for
// exceptions: nlohmann, assimp and the standard library may throw, callers get a Status.
absl::StatusOr<SceneDesc> ParseSceneText(const std::string& json_text,
                                         const std::filesystem::path& base_dir,
                                         scene_internal::MeshFiles mesh_files) {
  try {
    SCENE_ASSIGN_OR_RETURN(const Json root, scene_internal::ParseJsonText(json_text));
    return ParseSceneJson(root, base_dir, mesh_files);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("scene: out of memory while loading");
  } catch (const nlohmann::json::exception& exception) {
    return absl::InvalidArgumentError(absl::StrCat("scene: invalid JSON: ", exception.what()));
  } catch (const std::exception& exception) {
    return absl::InternalError(absl::StrCat("scene: unexpected error: ", exception.what()));
  }
}

// The scene file at `scene_path`, its mesh paths relative to the file's folder.
absl::StatusOr<SceneDesc> ParseSceneFile(const std::filesystem::path& scene_path,
                                         scene_internal::MeshFiles mesh_files) {
  try {
    SCENE_ASSIGN_OR_RETURN(const std::string text,
                           scene_internal::ReadWholeFile(scene_path, "scene file"));
    std::error_code error;
    std::filesystem::path absolute = std::filesystem::absolute(scene_path, error);
    if (error) absolute = scene_path;
    return ParseSceneText(text, absolute.parent_path(), mesh_files);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("scene: out of memory while loading");
  } catch (const std::exception& exception) {
    return absl::InternalError(absl::StrCat("scene: unexpected error: ", exception.what()));
  }
}

}  // namespace

absl::StatusOr<SceneDesc> ParseScene(const std::string& json_text,
                                     const std::filesystem::path& base_dir) {
  return ParseSceneText(json_text, base_dir, scene_internal::MeshFiles::kImport);
}

absl::StatusOr<SceneDesc> LoadSceneFile(const std::filesystem::path& scene_path) {
  return ParseSceneFile(scene_path, scene_internal::MeshFiles::kImport);
}

absl::StatusOr<RenderDefaults> CheckSceneFile(const std::filesystem::path& scene_path) {
  SCENE_ASSIGN_OR_RETURN(const SceneDesc scene,
                         ParseSceneFile(scene_path, scene_internal::MeshFiles::kFindOnly));
  return scene.defaults;
}

absl::StatusOr<RenderDefaults> LoadSceneDefaults(const std::filesystem::path& scene_path) {
  try {
    SCENE_ASSIGN_OR_RETURN(const std::string text,
                           scene_internal::ReadWholeFile(scene_path, "scene file"));
    SCENE_ASSIGN_OR_RETURN(const Json root, scene_internal::ParseJsonText(text));
    if (!root.is_object()) return InvalidAt("scene", "must be a JSON object");
    RenderDefaults defaults;
    if (const auto image = root.find("image"); image != root.end()) {
      SCENE_RETURN_IF_ERROR(ParseImage(*image, &defaults));
    }
    if (const auto render = root.find("render"); render != root.end()) {
      SCENE_RETURN_IF_ERROR(ParseRender(*render, &defaults));
    }
    return defaults;
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("scene: out of memory while loading");
  } catch (const std::exception& exception) {
    return absl::InternalError(absl::StrCat("scene: unexpected error: ", exception.what()));
  }
}

}  // namespace tilecast
