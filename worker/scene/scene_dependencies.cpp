// ListSceneDependencies: the files a scene pulls in, found from the scene JSON and the mesh
// files' text headers (OBJ mtllib lines, glTF buffer/image URIs) without importing any mesh.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <set>
#include <string>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "worker/scene/confined_path.h"
#include "worker/scene/json_fields.h"
#include "worker/scene/json_text.h"
#include "worker/scene/mesh_validation.h"
#include "worker/scene/scene_loader.h"
#include "worker/scene/scene_parser.h"
#include "worker/scene/status_macros.h"

namespace tilecast {
namespace {

namespace fs = std::filesystem;
using scene_internal::Json;

struct MeshFileField {
  std::string json_path;  // "objects[2].file", for messages.
  std::string file;       // As written.
};

// The "file" of every mesh object, groups included, as written. Malformed parts are skipped:
// LoadSceneFile reports them; this only needs to find the files.
void CollectMeshFiles(const Json& objects, const std::string& path, int depth,
                      std::vector<MeshFileField>* files) {
  if (!objects.is_array() || depth > scene_internal::kMaxGroupDepth) return;
  for (size_t i = 0; i < objects.size(); ++i) {
    const Json& object = objects[i];
    const std::string object_path = scene_internal::ElementPath(path, i);
    if (!object.is_object()) continue;
    const auto type = object.find("type");
    if (type == object.end() || !type->is_string()) continue;
    if (*type == "mesh") {
      const auto file = object.find("file");
      if (file != object.end() && file->is_string() && !file->get<std::string>().empty()) {
        files->push_back(
            {scene_internal::FieldPath(object_path, "file"), file->get<std::string>()});
      }
    } else if (*type == "group") {
      const auto children = object.find("children");
      if (children != object.end()) {
        CollectMeshFiles(*children, scene_internal::FieldPath(object_path, "children"), depth + 1,
                         files);
      }
    }
  }
}

// glTF URIs are RFC 3986 references: "my%20file.bin" names "my file.bin".
std::string PercentDecode(absl::string_view uri) {
  std::string decoded;
  decoded.reserve(uri.size());
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && absl::ascii_isxdigit(uri[i + 1]) &&
        absl::ascii_isxdigit(uri[i + 2])) {
      decoded.push_back(
          static_cast<char>(std::stoi(std::string(uri.substr(i + 1, 2)), nullptr, 16)));
      i += 2;
    } else {
      decoded.push_back(uri[i]);
    }
  }
  return decoded;
}

// A file a mesh file names. Required: the import fails without it (a texture image), so a
// missing one is refused at submit; otherwise the importer goes on without it (an OBJ without
// its .mtl gets a default material), and so does the bundle.
struct Reference {
  std::string name;
  bool required = false;
};

// File names an OBJ pulls in: its mtllib lines. Like assimp, the rest of the line is one name.
std::vector<Reference> ObjReferences(const fs::path& obj_path) {
  std::vector<Reference> names;
  std::ifstream in(obj_path, std::ios::binary);
  std::string line;
  while (std::getline(in, line)) {
    absl::string_view rest = absl::StripLeadingAsciiWhitespace(line);
    if (!absl::ConsumePrefix(&rest, "mtllib")) continue;
    if (rest.empty() || !absl::ascii_isspace(static_cast<unsigned char>(rest.front()))) continue;
    rest = absl::StripAsciiWhitespace(rest);
    if (!rest.empty()) names.push_back({std::string(rest), false});
  }
  return names;
}

// The diffuse texture images of an MTL file (map_Kd lines, the file name last, after any
// options such as "-s 2 2 1"), which the importer reads as the materials' image textures.
std::vector<Reference> MtlReferences(const fs::path& mtl_path) {
  std::vector<Reference> names;
  std::ifstream in(mtl_path, std::ios::binary);
  std::string line;
  while (std::getline(in, line)) {
    absl::string_view rest = absl::StripLeadingAsciiWhitespace(line);
    if (!absl::ConsumePrefix(&rest, "map_Kd")) continue;
    if (rest.empty() || !absl::ascii_isspace(static_cast<unsigned char>(rest.front()))) continue;
    rest = absl::StripAsciiWhitespace(rest);
    const size_t last_space = rest.find_last_of(" \t");
    if (last_space != absl::string_view::npos) rest.remove_prefix(last_space + 1);
    if (!rest.empty()) names.push_back({std::string(rest), true});
  }
  return names;
}

// External buffers and images of a glTF JSON document (data: URIs are embedded, not files).
std::vector<Reference> GltfJsonReferences(absl::string_view json_text) {
  std::vector<Reference> names;
  absl::StatusOr<Json> document =
      scene_internal::ParseJsonText(json_text, scene_internal::DuplicateKeys::kKeepLast);
  if (!document.ok() || !document->is_object()) return names;
  for (const char* list : {"buffers", "images"}) {
    const auto entries = document->find(list);
    if (entries == document->end() || !entries->is_array()) continue;
    for (const Json& entry : *entries) {
      if (!entry.is_object()) continue;
      const auto uri = entry.find("uri");
      if (uri == entry.end() || !uri->is_string()) continue;
      const std::string value = uri->get<std::string>();
      if (value.empty() || absl::StartsWithIgnoreCase(value, "data:")) continue;
      names.push_back({PercentDecode(value), std::string(list) == "images"});
    }
  }
  return names;
}

// A .glb starts with a 12-byte header and a JSON chunk; only that chunk is read.
std::vector<Reference> GlbReferences(const fs::path& glb_path) {
  std::ifstream in(glb_path, std::ios::binary);
  unsigned char header[20];
  if (!in.read(reinterpret_cast<char*>(header), sizeof(header))) return {};
  const auto read_u32 = [&header](size_t offset) {
    return static_cast<uint32_t>(header[offset]) | static_cast<uint32_t>(header[offset + 1]) << 8 |
           static_cast<uint32_t>(header[offset + 2]) << 16 |
           static_cast<uint32_t>(header[offset + 3]) << 24;
  };
  constexpr uint32_t kMagicGltf = 0x46546C67;  // "glTF"
  constexpr uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
  const uint32_t json_length = read_u32(12);
  if (read_u32(0) != kMagicGltf || read_u32(16) != kChunkJson) return {};
  // The whole file's length bounds the chunk, so a corrupt header cannot make us allocate 4 GB.
  std::error_code error;
  const uintmax_t file_size = fs::file_size(glb_path, error);
  if (error || json_length > file_size) return {};
  std::string json_text(json_length, '\0');
  if (!in.read(json_text.data(), json_length)) return {};
  return GltfJsonReferences(json_text);
}

std::vector<Reference> ReferencedFileNames(const fs::path& mesh_path) {
  const std::string extension = absl::AsciiStrToLower(mesh_path.extension().string());
  if (extension == ".obj") return ObjReferences(mesh_path);
  if (extension == ".mtl") return MtlReferences(mesh_path);
  if (extension == ".gltf") {
    absl::StatusOr<std::string> text = scene_internal::ReadWholeFile(mesh_path, "glTF file");
    return text.ok() ? GltfJsonReferences(*text) : std::vector<Reference>{};
  }
  if (extension == ".glb") return GlbReferences(mesh_path);
  return {};
}

absl::StatusOr<std::vector<std::string>> ListDependencies(const fs::path& scene_path) {
  SCENE_ASSIGN_OR_RETURN(const std::string text,
                         scene_internal::ReadWholeFile(scene_path, "scene file"));
  SCENE_ASSIGN_OR_RETURN(const Json root, scene_internal::ParseJsonText(text));
  if (!root.is_object()) return absl::InvalidArgumentError("scene: must be a JSON object");
  std::vector<MeshFileField> mesh_files;
  if (const auto objects = root.find("objects"); objects != root.end()) {
    CollectMeshFiles(*objects, "objects", 0, &mesh_files);
  }

  // The same confinement as the loader, with the same messages, so that a user learns at
  // submit time what a worker would refuse.
  const fs::path scene_root = scene_internal::CanonicalRoot(scene_path.parent_path());
  std::set<std::string> dependencies;  // Sorted and without duplicates.
  std::set<fs::path> scanned_meshes;
  for (const MeshFileField& field : mesh_files) {
    absl::StatusOr<scene_internal::ConfinedPath> mesh =
        scene_internal::ResolveInsideRoot(scene_root, {}, field.file);
    if (!mesh.ok()) return scene_internal::InvalidAt(field.json_path, mesh.status().message());
    std::error_code error;
    if (!fs::is_regular_file(mesh->resolved, error)) {
      return absl::NotFoundError(
          absl::StrCat(scene_internal::MeshSubject(mesh->lexical.generic_string()),
                       ": file not found (resolved to ", mesh->resolved.string(), ")"));
    }
    dependencies.insert(mesh->lexical.generic_string());
    // The mesh file, then what it names (an OBJ's .mtl files, and their texture images).
    std::vector<scene_internal::ConfinedPath> to_scan = {*mesh};
    while (!to_scan.empty()) {
      const scene_internal::ConfinedPath file = std::move(to_scan.back());
      to_scan.pop_back();
      if (!scanned_meshes.insert(file.resolved).second) continue;
      for (const Reference& reference : ReferencedFileNames(file.resolved)) {
        absl::StatusOr<scene_internal::ConfinedPath> referenced = scene_internal::ResolveInsideRoot(
            scene_root, file.lexical.parent_path(), reference.name);
        if (!referenced.ok()) {
          return absl::InvalidArgumentError(
              absl::StrCat(scene_internal::MeshSubject(mesh->lexical.generic_string()), ": ",
                           referenced.status().message()));
        }
        if (fs::is_regular_file(referenced->resolved, error)) {
          dependencies.insert(referenced->lexical.generic_string());
          to_scan.push_back(*referenced);
        } else if (reference.required) {
          return absl::NotFoundError(absl::StrCat(
              scene_internal::MeshSubject(mesh->lexical.generic_string()), ": texture image \"",
              reference.name, "\" named in ", file.lexical.generic_string(),
              ": file not found (resolved to ", referenced->resolved.string(), ")"));
        }
      }
    }
  }
  // The scene's own image textures.
  if (const auto materials = root.find("materials");
      materials != root.end() && materials->is_object()) {
    for (const auto& [name, material] : materials->items()) {
      if (!material.is_object()) continue;
      const auto texture = material.find("diffuse_texture");
      if (texture == material.end() || !texture->is_object()) continue;
      const auto type = texture->find("type");
      const auto file = texture->find("file");
      if (type == texture->end() || *type != "image" || file == texture->end() ||
          !file->is_string()) {
        continue;  // Not an image texture, or one the loader refuses with its own message.
      }
      const std::string field = scene_internal::FieldPath(
          scene_internal::FieldPath(scene_internal::FieldPath("materials", name),
                                    "diffuse_texture"),
          "file");
      const std::string written = file->get<std::string>();
      absl::StatusOr<scene_internal::ConfinedPath> image =
          scene_internal::ResolveInsideRoot(scene_root, {}, written);
      if (!image.ok()) return scene_internal::InvalidAt(field, image.status().message());
      std::error_code error;
      if (!fs::is_regular_file(image->resolved, error)) {
        return absl::NotFoundError(absl::StrCat(field, ": \"", written,
                                                "\": file not found (resolved to ",
                                                image->resolved.string(), ")"));
      }
      dependencies.insert(image->lexical.generic_string());
    }
  }
  return std::vector<std::string>(dependencies.begin(), dependencies.end());
}

}  // namespace

absl::StatusOr<std::vector<std::string>> ListSceneDependencies(
    const std::filesystem::path& scene_path) {
  try {
    return ListDependencies(scene_path);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("scene: out of memory while listing dependencies");
  } catch (const std::exception& exception) {
    return absl::InternalError(absl::StrCat("scene: unexpected error: ", exception.what()));
  }
}

}  // namespace tilecast
