// Reads one mesh file into a single object-space MeshData: PLY through tilecast's own reader
// (ply_reader.h), the other formats through assimp, with the file's node hierarchy applied (glTF
// files place their meshes with node transforms) and the file's own materials converted to
// MaterialDesc.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "worker/core/scene_desc.h"

namespace tilecast::scene_internal {

struct ImportedMesh {
  // triangle_materials is left empty: the scene decides whether the file's materials are used.
  // normals are the file's own, or empty when some mesh in the file has none: nothing is
  // generated here.
  std::shared_ptr<MeshData> mesh;
  // The materials the triangles use, named "<mesh name>:<material name>".
  std::vector<MaterialDesc> materials;
  // One per triangle: index into `materials`.
  std::vector<uint32_t> triangle_material;
  // False when the file has no materials of its own (assimp then supplies its grey
  // "DefaultMaterial"), so the scene must give one.
  bool has_own_materials = false;
};

// `mesh_name` is the path as written in the scene; it names the mesh and its materials in
// messages. The file must exist (the caller reports NOT_FOUND). The files it pulls in are read
// only from inside `root` (canonical; see confined_path.h): one outside is treated as missing.
// Errors: INVALID_ARGUMENT for a format neither reader knows, a file it cannot parse, or invalid
// content.
absl::StatusOr<ImportedMesh> ImportMeshFile(const std::filesystem::path& resolved_path,
                                            absl::string_view mesh_name,
                                            const std::filesystem::path& root);

}  // namespace tilecast::scene_internal
