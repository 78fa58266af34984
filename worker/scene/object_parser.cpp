// "objects": spheres, meshes (files or inline) and groups (docs/scene-format.md, "objects").
#include <array>
#include <cmath>
#include <limits>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "worker/scene/mesh_validation.h"
#include "worker/scene/scene_parser.h"
#include "worker/scene/status_macros.h"
#include "worker/scene/transform_parser.h"

namespace tilecast::scene_internal {
namespace {

constexpr std::array<absl::string_view, 3> kObjectTypes = {"sphere", "mesh", "group"};
constexpr std::array<absl::string_view, 3> kNormalsModes = {"file", "flat", "smooth"};

std::string DefinedMaterialsList(const std::map<std::string, uint32_t>& materials) {
  if (materials.empty()) return "the scene defines no materials";
  std::vector<absl::string_view> names;
  for (const auto& [name, unused] : materials) names.push_back(name);
  return absl::StrCat("defined: ", absl::StrJoin(names, ", "));
}

}  // namespace

absl::Status ObjectParser::ParseObjectList(const Json& objects, const std::string& path,
                                           const glm::dmat4& parent_to_world, int depth) {
  if (!objects.is_array()) {
    return InvalidAt(path, absl::StrCat("must be an array, not ", JsonTypeName(objects)));
  }
  for (size_t i = 0; i < objects.size(); ++i) {
    SCENE_RETURN_IF_ERROR(ParseObject(objects[i], ElementPath(path, i), parent_to_world, depth));
  }
  return absl::OkStatus();
}

absl::Status ObjectParser::ParseObject(const Json& value, const std::string& path,
                                       const glm::dmat4& parent_to_world, int depth) {
  absl::StatusOr<std::string> type_or = ReadTypeField(value, path);
  if (!type_or.ok()) return type_or.status();
  const std::string& type = *type_or;

  if (type == "sphere") {
    SCENE_ASSIGN_OR_RETURN(
        const ObjectReader sphere,
        ObjectReader::Open(value, path,
                           {"type", "name", "center", "radius", "material", "transform"}));
    SCENE_ASSIGN_OR_RETURN(const glm::dmat4 object_to_world,
                           ObjectToWorld(sphere, parent_to_world));
    return ParseSphere(sphere, object_to_world);
  }
  if (type == "mesh") {
    SCENE_ASSIGN_OR_RETURN(
        const ObjectReader mesh,
        ObjectReader::Open(value, path,
                           {"type", "name", "file", "positions", "triangles", "normals", "uvs",
                            "crease_angle_deg", "material", "transform"}));
    SCENE_ASSIGN_OR_RETURN(const glm::dmat4 object_to_world, ObjectToWorld(mesh, parent_to_world));
    return ParseMesh(mesh, object_to_world);
  }
  if (type == "group") {
    SCENE_ASSIGN_OR_RETURN(
        const ObjectReader group,
        ObjectReader::Open(value, path, {"type", "name", "transform", "children"}));
    std::string unused_name;
    SCENE_RETURN_IF_ERROR(group.GetString("name", Presence::kOptional, &unused_name));
    if (depth >= kMaxGroupDepth) {
      return InvalidAt(path, absl::StrCat("groups nest deeper than ", kMaxGroupDepth, " levels"));
    }
    SCENE_ASSIGN_OR_RETURN(const glm::dmat4 group_to_world, ObjectToWorld(group, parent_to_world));
    SCENE_ASSIGN_OR_RETURN(const Json* children, group.Require("children"));
    return ParseObjectList(*children, group.PathOf("children"), group_to_world, depth + 1);
  }
  return InvalidAt(
      FieldPath(path, "type"),
      UnknownNameMessage(absl::StrCat("unknown object type \"", type, "\""), type, kObjectTypes));
}

absl::StatusOr<glm::dmat4> ObjectParser::ObjectToWorld(const ObjectReader& object,
                                                       const glm::dmat4& parent_to_world) const {
  const Json* transform = object.Find("transform");
  if (transform == nullptr) return parent_to_world;
  SCENE_ASSIGN_OR_RETURN(const glm::dmat4 object_to_parent,
                         ParseTransform(*transform, object.PathOf("transform")));
  const glm::dmat4 object_to_world = parent_to_world * object_to_parent;
  if (!IsFinite(object_to_world)) {
    return InvalidAt(object.PathOf("transform"),
                     "combined with the enclosing groups' transforms, it overflows");
  }
  return object_to_world;
}

absl::StatusOr<uint32_t> ObjectParser::MaterialIndex(const ObjectReader& object) const {
  std::string name;
  SCENE_RETURN_IF_ERROR(object.GetString("material", Presence::kRequired, &name));
  const auto it = materials_.find(name);
  if (it == materials_.end()) {
    return InvalidAt(
        object.PathOf("material"),
        absl::StrCat("unknown material \"", name, "\" (", DefinedMaterialsList(materials_), ")"));
  }
  return it->second;
}

absl::Status ObjectParser::ParseSphere(const ObjectReader& sphere,
                                       const glm::dmat4& object_to_world) {
  std::string unused_name;
  SCENE_RETURN_IF_ERROR(sphere.GetString("name", Presence::kOptional, &unused_name));
  SphereDesc out;
  SCENE_RETURN_IF_ERROR(sphere.GetVec3("center", Presence::kRequired, &out.center));
  SCENE_RETURN_IF_ERROR(sphere.GetNumber("radius", Presence::kRequired, &out.radius));
  if (!(out.radius > 0.0)) {
    return InvalidAt(sphere.PathOf("radius"), absl::StrCat("must be > 0, got ", out.radius));
  }
  SCENE_ASSIGN_OR_RETURN(out.material, MaterialIndex(sphere));

  // Spheres are analytic, so they are placed in world space here rather than instanced.
  const std::optional<double> scale = UniformScaleOf(object_to_world);
  if (!scale.has_value()) {
    return InvalidAt(sphere.path(),
                     "a sphere needs a uniform-scale transform (its own and its groups' "
                     "transforms combined must not scale unevenly or shear)");
  }
  out.center = glm::dvec3(object_to_world * glm::dvec4(out.center, 1.0));
  out.radius *= *scale;
  if (!std::isfinite(out.center.x) || !std::isfinite(out.center.y) ||
      !std::isfinite(out.center.z) || !std::isfinite(out.radius) || !(out.radius > 0.0)) {
    return InvalidAt(sphere.path(), "the transformed sphere is not finite");
  }
  scene_->spheres.push_back(out);
  return absl::OkStatus();
}

absl::Status ObjectParser::ParseMesh(const ObjectReader& object,
                                     const glm::dmat4& object_to_world) {
  std::string unused_name;
  SCENE_RETURN_IF_ERROR(object.GetString("name", Presence::kOptional, &unused_name));
  const bool has_file = object.Has("file");
  const bool has_inline = object.Has("positions") || object.Has("triangles");
  if (has_file && has_inline) {
    return InvalidAt(object.PathOf("file"),
                     "give either file or inline positions + triangles, not both");
  }
  if (!has_file && !has_inline) {
    return InvalidAt(object.PathOf("file"),
                     "missing required field (a mesh needs a file, or positions and triangles)");
  }
  if (has_file && object.Has("uvs")) {
    return InvalidAt(object.PathOf("uvs"),
                     "only for inline meshes; a mesh file brings its own (its first UV set)");
  }
  SCENE_ASSIGN_OR_RETURN(const NormalsChoice normals, ReadNormalsChoice(object, has_file));

  MeshInstanceDesc instance;
  instance.object_to_world = object_to_world;
  if (has_file) {
    std::string file;
    SCENE_RETURN_IF_ERROR(object.GetString("file", Presence::kRequired, &file));
    SCENE_ASSIGN_OR_RETURN(instance.mesh, LoadMeshFile(object, file, normals));
  } else {
    SCENE_ASSIGN_OR_RETURN(instance.mesh, ParseInlineMesh(object, normals));
  }
  MeshEntry& entry = meshes_[instance.mesh];
  if (object.Has("material")) {
    SCENE_ASSIGN_OR_RETURN(instance.material, MaterialIndex(object));
  } else if (entry.file.has_value() && files_[*entry.file].imported.has_own_materials) {
    entry.uses_file_materials = true;
    files_[*entry.file].uses_file_materials = true;
  } else {
    return InvalidAt(object.PathOf("material"),
                     has_file ? absl::StrCat("missing required field (mesh \"", entry.mesh->name,
                                             "\" has no materials of its own)")
                              : std::string("missing required field"));
  }
  scene_->mesh_instances.push_back(instance);
  return absl::OkStatus();
}

absl::StatusOr<ObjectParser::NormalsChoice> ObjectParser::ReadNormalsChoice(
    const ObjectReader& object, bool has_file) const {
  NormalsChoice choice;
  using Mode = NormalsChoice::Mode;
  // One field for both kinds of mesh: an inline mesh may list its normals, and any mesh may ask
  // for flat or generated ones, so that "normals" says in one place where they come from.
  if (const Json* normals = object.Find("normals")) {
    const std::string path = object.PathOf("normals");
    if (normals->is_array()) {
      if (has_file) {
        return InvalidAt(path,
                         "an array of normals is only for inline meshes; with file, give \"file\", "
                         "\"flat\" or \"smooth\"");
      }
      choice.mode = Mode::kArray;
    } else if (normals->is_string()) {
      const std::string mode = normals->get<std::string>();
      if (mode == "file") {
        if (!has_file) {
          return InvalidAt(path,
                           "\"file\" is only for mesh files; an inline mesh takes an array of "
                           "normals, \"flat\" or \"smooth\"");
        }
        choice.mode = Mode::kFile;
      } else if (mode == "flat") {
        choice.mode = Mode::kFlat;
      } else if (mode == "smooth") {
        choice.mode = Mode::kSmooth;
      } else {
        return InvalidAt(path, UnknownNameMessage(absl::StrCat("unknown normals \"", mode, "\""),
                                                  mode, kNormalsModes));
      }
    } else {
      return InvalidAt(path, absl::StrCat("must be \"file\", \"flat\", \"smooth\" or an array of "
                                          "normals, not ",
                                          JsonTypeName(*normals)));
    }
  }
  if (object.Has("crease_angle_deg")) {
    const std::string path = object.PathOf("crease_angle_deg");
    SCENE_RETURN_IF_ERROR(
        object.GetNumber("crease_angle_deg", Presence::kRequired, &choice.crease_angle_deg));
    // Not with the default either: whether the default generates normals depends on the file,
    // and an angle that silently does nothing for some files would mislead.
    if (choice.mode != Mode::kSmooth) {
      return InvalidAt(path, "only allowed with \"normals\": \"smooth\"");
    }
    if (!(choice.crease_angle_deg >= 0.0 && choice.crease_angle_deg <= 180.0)) {
      return InvalidAt(path,
                       absl::StrCat("must be in [0, 180] degrees, got ", choice.crease_angle_deg));
    }
  }
  return choice;
}

absl::StatusOr<uint32_t> ObjectParser::LoadMeshFile(const ObjectReader& object,
                                                    const std::string& file,
                                                    const NormalsChoice& normals) {
  const std::string file_path = object.PathOf("file");
  if (file.empty()) return InvalidAt(file_path, "must not be empty");
  // Before anything on disk is looked at: a path outside the scene's folder gets one message
  // whether or not its target exists.
  absl::StatusOr<ConfinedPath> confined = ResolveInsideRoot(root_, {}, file);
  if (!confined.ok()) return InvalidAt(file_path, confined.status().message());
  const std::string mesh_name = confined->lexical.generic_string();
  const std::filesystem::path& resolved = confined->resolved;
  std::error_code error;

  const std::filesystem::file_status status = std::filesystem::status(resolved, error);
  if (!std::filesystem::exists(status)) {
    return absl::NotFoundError(absl::StrCat(MeshSubject(mesh_name),
                                            ": file not found (resolved to ", resolved.string(),
                                            "); referenced by ", file_path));
  }
  if (!std::filesystem::is_regular_file(status)) {
    return InvalidAt(file_path, absl::StrCat(MeshSubject(mesh_name), " is not a regular file (",
                                             resolved.string(), ")"));
  }
  // Different spellings of one file ("a.obj", "./a.obj", a symlink) are one import: `resolved`
  // has every symlink resolved.
  size_t file_index = files_.size();
  if (const auto it = file_by_path_.find(resolved); it != file_by_path_.end()) {
    file_index = it->second;
  } else if (mesh_files_ == MeshFiles::kFindOnly) {
    ImportedMesh unread;
    unread.mesh = std::make_shared<MeshData>();
    unread.mesh->name = mesh_name;
    // Not known without reading the file: an object without `material` is left to the loader.
    unread.has_own_materials = true;
    files_.push_back(FileEntry{.imported = std::move(unread)});
    file_by_path_.emplace(resolved, file_index);
  } else {
    SCENE_ASSIGN_OR_RETURN(ImportedMesh imported, ImportMeshFile(resolved, mesh_name, root_));
    files_.push_back(FileEntry{.imported = std::move(imported)});
    file_by_path_.emplace(resolved, file_index);
  }
  const std::shared_ptr<MeshData>& imported = files_[file_index].imported.mesh;
  if (mesh_files_ == MeshFiles::kFindOnly) {
    const uint32_t index = static_cast<uint32_t>(meshes_.size());
    meshes_.push_back(MeshEntry{.mesh = imported, .file = file_index});
    return index;
  }
  const bool file_has_normals = !imported->normals.empty();

  using Mode = NormalsChoice::Mode;
  NormalsSource source = NormalsSource::kAsImported;
  double crease_angle_deg = 0.0;  // Only kSmooth has one; a fixed value keeps the key exact.
  switch (normals.mode) {
    case Mode::kFile:
      if (!file_has_normals) {
        return InvalidAt(object.PathOf("normals"),
                         absl::StrCat("is \"file\", but ", MeshSubject(mesh_name),
                                      " has no normals (or not for every mesh in it); give "
                                      "\"smooth\" or \"flat\""));
      }
      break;
    case Mode::kFlat:
      if (file_has_normals) source = NormalsSource::kFlat;
      break;
    case Mode::kDefault:
      // The file's normals when it has them: its author chose them. Otherwise smooth ones, so
      // that a curved model such as the shipped cow is not shown faceted; a box keeps its edges
      // (kDefaultCreaseAngleDeg).
      if (!file_has_normals) {
        source = NormalsSource::kSmooth;
        crease_angle_deg = normals.crease_angle_deg;
      }
      break;
    case Mode::kSmooth:
      source = NormalsSource::kSmooth;
      crease_angle_deg = normals.crease_angle_deg;
      break;
    case Mode::kArray:  // ReadNormalsChoice refuses an array with file.
      return absl::InternalError(absl::StrCat(object.PathOf("normals"), ": array with file"));
  }
  const auto key = std::make_tuple(resolved, source, crease_angle_deg);
  if (const auto it = mesh_by_file_.find(key); it != mesh_by_file_.end()) return it->second;

  std::shared_ptr<MeshData> mesh;
  switch (source) {
    case NormalsSource::kAsImported:
      mesh = imported;
      break;
    case NormalsSource::kFlat:
      mesh = std::make_shared<MeshData>(*imported);
      mesh->normals = {};
      break;
    case NormalsSource::kSmooth: {
      SCENE_ASSIGN_OR_RETURN(
          MeshData smooth, WithSmoothNormals(*imported, crease_angle_deg, MeshSubject(mesh_name)));
      mesh = std::make_shared<MeshData>(std::move(smooth));
      break;
    }
  }
  const uint32_t index = static_cast<uint32_t>(meshes_.size());
  meshes_.push_back(MeshEntry{.mesh = std::move(mesh), .file = file_index});
  mesh_by_file_.emplace(key, index);
  return index;
}

absl::StatusOr<uint32_t> ObjectParser::ParseInlineMesh(const ObjectReader& object,
                                                       const NormalsChoice& normals_choice) {
  auto mesh = std::make_shared<MeshData>();
  mesh->name = object.path();

  SCENE_ASSIGN_OR_RETURN(const Json* positions, object.Require("positions"));
  const std::string positions_path = object.PathOf("positions");
  if (!positions->is_array() || positions->empty()) {
    return InvalidAt(positions_path, "must be a non-empty array of [x, y, z] positions");
  }
  if (positions->size() > std::numeric_limits<uint32_t>::max()) {
    return InvalidAt(positions_path, "has more positions than 32-bit indices allow");
  }
  // Out-of-range values are counted, not reported one by one, like those of mesh files.
  size_t bad_coordinates = 0;
  mesh->positions.reserve(positions->size());
  for (size_t i = 0; i < positions->size(); ++i) {
    const Json& position = (*positions)[i];
    const std::string position_path = ElementPath(positions_path, i);
    if (!position.is_array() || position.size() != 3) {
      return InvalidAt(position_path, "must be an array of 3 numbers");
    }
    glm::vec3 vertex;
    for (int axis = 0; axis < 3; ++axis) {
      const Json& coordinate = position[static_cast<size_t>(axis)];
      if (!coordinate.is_number()) {
        return InvalidAt(ElementPath(position_path, static_cast<size_t>(axis)),
                         absl::StrCat("must be a number, not ", JsonTypeName(coordinate)));
      }
      const double value = coordinate.get<double>();
      const bool valid = std::isfinite(value) && std::abs(value) <= kMaxVertexCoordinate;
      bad_coordinates += valid ? 0 : 1;
      vertex[axis] = valid ? static_cast<float>(value) : 0.0f;
    }
    mesh->positions.push_back(vertex);
  }
  SCENE_RETURN_IF_ERROR(BadCoordinatesError(positions_path, bad_coordinates));

  SCENE_ASSIGN_OR_RETURN(const Json* triangles, object.Require("triangles"));
  const std::string triangles_path = object.PathOf("triangles");
  if (!triangles->is_array() || triangles->empty()) {
    return InvalidAt(triangles_path, "must be a non-empty array of [i, j, k] vertex indices");
  }
  const int64_t vertex_count = static_cast<int64_t>(mesh->positions.size());
  mesh->triangles.reserve(triangles->size());
  for (size_t t = 0; t < triangles->size(); ++t) {
    const Json& triangle = (*triangles)[t];
    const std::string triangle_path = ElementPath(triangles_path, t);
    if (!triangle.is_array() || triangle.size() != 3) {
      return InvalidAt(triangle_path, "must be an array of 3 vertex indices");
    }
    std::array<uint32_t, 3> indices;
    for (size_t corner = 0; corner < 3; ++corner) {
      const std::string index_path = ElementPath(triangle_path, corner);
      SCENE_ASSIGN_OR_RETURN(
          const int64_t index,
          ReadInteger(triangle[corner], index_path, 0, std::numeric_limits<uint32_t>::max()));
      if (index >= vertex_count) {
        return InvalidAt(index_path,
                         absl::StrCat("vertex index ", index, " is out of range (mesh ",
                                      object.path(), " has ", vertex_count, " positions)"));
      }
      indices[corner] = static_cast<uint32_t>(index);
    }
    mesh->triangles.push_back(indices);
  }

  if (const Json* normals = object.Find("normals");
      normals != nullptr && normals_choice.mode == NormalsChoice::Mode::kArray) {
    const std::string normals_path = object.PathOf("normals");
    if (!normals->is_array() || normals->size() != mesh->positions.size()) {
      return InvalidAt(normals_path, absl::StrCat("must be an array of ", mesh->positions.size(),
                                                  " normals, one per position"));
    }
    mesh->normals.reserve(normals->size());
    for (size_t i = 0; i < normals->size(); ++i) {
      SCENE_ASSIGN_OR_RETURN(const glm::dvec3 normal,
                             ReadVec3((*normals)[i], ElementPath(normals_path, i)));
      const double length = glm::length(normal);
      if (!(length > 0.0) || !std::isfinite(length)) {
        return InvalidAt(ElementPath(normals_path, i), "must be finite and not zero-length");
      }
      mesh->normals.emplace_back(normal / length);
    }
  }
  if (const Json* uvs = object.Find("uvs")) {
    const std::string uvs_path = object.PathOf("uvs");
    if (!uvs->is_array() || uvs->size() != mesh->positions.size()) {
      return InvalidAt(uvs_path, absl::StrCat("must be an array of ", mesh->positions.size(),
                                              " [u, v] pairs, one per position"));
    }
    mesh->uvs.reserve(uvs->size());
    for (size_t i = 0; i < uvs->size(); ++i) {
      const Json& uv = (*uvs)[i];
      const std::string uv_path = ElementPath(uvs_path, i);
      if (!uv.is_array() || uv.size() != 2) return InvalidAt(uv_path, "must be [u, v]");
      SCENE_ASSIGN_OR_RETURN(const float u, ReadFloat(uv[0], ElementPath(uv_path, 0)));
      SCENE_ASSIGN_OR_RETURN(const float v, ReadFloat(uv[1], ElementPath(uv_path, 1)));
      mesh->uvs.emplace_back(u, v);
    }
  }
  SCENE_RETURN_IF_ERROR(ValidateMeshData(*mesh, object.path()));
  // Without "normals" an inline mesh stays as written, flat: it is the scene author's own data,
  // usually a few planar faces, not a model made elsewhere.
  if (normals_choice.mode == NormalsChoice::Mode::kSmooth) {
    SCENE_ASSIGN_OR_RETURN(
        MeshData smooth, WithSmoothNormals(*mesh, normals_choice.crease_angle_deg, object.path()));
    *mesh = std::move(smooth);
  }

  const uint32_t index = static_cast<uint32_t>(meshes_.size());
  MeshEntry entry;
  entry.mesh = std::move(mesh);
  meshes_.push_back(std::move(entry));
  return index;
}

void ObjectParser::Finish() {
  // A file's materials once, however many of its normals variants use them.
  for (FileEntry& file : files_) {
    if (!file.uses_file_materials) continue;
    file.first_material = static_cast<uint32_t>(scene_->materials.size());
    for (MaterialDesc& material : file.imported.materials) {
      scene_->materials.push_back(std::move(material));
    }
  }
  for (MeshEntry& entry : meshes_) {
    if (entry.uses_file_materials) {
      // Every variant keeps the file's triangles in order, so the file's mapping fits it.
      const FileEntry& file = files_[*entry.file];
      entry.mesh->triangle_materials.reserve(file.imported.triangle_material.size());
      for (const uint32_t local : file.imported.triangle_material) {
        entry.mesh->triangle_materials.push_back(file.first_material + local);
      }
    }
    scene_->meshes.push_back(std::move(entry.mesh));
  }
  meshes_.clear();
  files_.clear();
  file_by_path_.clear();
  mesh_by_file_.clear();
}

}  // namespace tilecast::scene_internal
