// The parts of a scene file, each parsed from its JSON value into scene_desc.h types. Internal
// to the scene loader; scene_loader.cc ties them together.
#pragma once

#include <cstdint>
#include <filesystem>
#include <glm/glm.hpp>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/types/render_settings.h"
#include "worker/core/scene_desc.h"
#include "worker/scene/confined_path.h"
#include "worker/scene/json_fields.h"
#include "worker/scene/mesh_import.h"
#include "worker/scene/mesh_normals.h"

namespace tilecast::scene_internal {

// Bounds of the numeric settings (docs/scene-format.md): the render limits of RenderSettings,
// which the renderer, the coordinator and the CLI enforce too.
using ::tilecast::kMaxDepth;
using ::tilecast::kMaxImageSide;
using ::tilecast::kMaxSpp;
inline constexpr int kMaxAreaLightSamples = ::tilecast::kMaxLightSamples;
inline constexpr int kMaxGroupDepth = 100;

// `path` is the material's JSON path ("materials.glass"); `name` becomes MaterialDesc::name.
// Image texture files resolve inside `root` (the scene's folder, canonical).
absl::StatusOr<MaterialDesc> ParseMaterial(const Json& value, const std::string& path,
                                           const std::string& name,
                                           const std::filesystem::path& root);

absl::StatusOr<LightDesc> ParseLight(const Json& value, const std::string& path);

// Walks "objects" (spheres, meshes, groups), placing spheres in world space and meshes as
// instances; each mesh file is imported once, and shared by all its instances that ask for the
// same normals.
// kImport reads every mesh file; kFindOnly checks that each is found inside the scene's folder
// and is a regular file, and leaves its contents (and what depends on them: whether it has
// materials or normals of its own) to whoever loads the scene; its meshes come out empty.
enum class MeshFiles { kImport, kFindOnly };

class ObjectParser {
 public:
  // `materials` maps the scene's own material names to indices in scene->materials.
  ObjectParser(const std::filesystem::path& base_dir,
               const std::map<std::string, uint32_t>& materials, SceneDesc* scene,
               MeshFiles mesh_files = MeshFiles::kImport)
      : root_(CanonicalRoot(base_dir)),
        materials_(materials),
        scene_(scene),
        mesh_files_(mesh_files) {}

  absl::Status ParseObjectList(const Json& objects, const std::string& path,
                               const glm::dmat4& parent_to_world, int depth);

  // Appends the file materials that instances without their own material need, and moves the
  // meshes into scene->meshes. Call once, after the last ParseObjectList.
  void Finish();

 private:
  // A mesh object's "normals" and "crease_angle_deg" as written (docs/scene-format.md,
  // "Normals").
  struct NormalsChoice {
    enum class Mode { kDefault, kArray, kFile, kFlat, kSmooth };
    Mode mode = Mode::kDefault;
    double crease_angle_deg = kDefaultCreaseAngleDeg;
  };
  // One per mesh file, however many normals variants of it the scene asks for.
  struct FileEntry {
    ImportedMesh imported;  // The file's own normals, when it has them for every mesh.
    bool uses_file_materials = false;
    uint32_t first_material = 0;  // Where Finish put imported.materials in scene_->materials.
  };
  struct MeshEntry {
    std::shared_ptr<MeshData> mesh;
    std::optional<size_t> file;  // Index into files_, for a mesh from a file.
    bool uses_file_materials = false;
  };
  // What a file mesh's MeshData is made from; part of the key that shares it between objects.
  enum class NormalsSource { kAsImported, kFlat, kSmooth };

  absl::Status ParseObject(const Json& value, const std::string& path,
                           const glm::dmat4& parent_to_world, int depth);
  absl::Status ParseSphere(const ObjectReader& object, const glm::dmat4& object_to_world);
  absl::Status ParseMesh(const ObjectReader& object, const glm::dmat4& object_to_world);
  absl::StatusOr<NormalsChoice> ReadNormalsChoice(const ObjectReader& object, bool has_file) const;
  absl::StatusOr<uint32_t> ParseInlineMesh(const ObjectReader& object,
                                           const NormalsChoice& normals);
  absl::StatusOr<uint32_t> LoadMeshFile(const ObjectReader& object, const std::string& file,
                                        const NormalsChoice& normals);
  // The object's own "transform" applied after the parent's.
  absl::StatusOr<glm::dmat4> ObjectToWorld(const ObjectReader& object,
                                           const glm::dmat4& parent_to_world) const;
  absl::StatusOr<uint32_t> MaterialIndex(const ObjectReader& object) const;

  // The scene's folder, canonical: every file the scene reads must lie inside it.
  std::filesystem::path root_;
  const std::map<std::string, uint32_t>& materials_;
  SceneDesc* scene_;
  MeshFiles mesh_files_;
  std::vector<MeshEntry> meshes_;  // Same indices as scene_->meshes will have.
  std::vector<FileEntry> files_;
  std::map<std::filesystem::path, size_t> file_by_path_;  // Canonical path -> files_ index.
  // (canonical path, normals source, crease angle) -> meshes_ index: objects that use one file
  // with the same normals share its MeshData, and only those.
  std::map<std::tuple<std::filesystem::path, NormalsSource, double>, uint32_t> mesh_by_file_;
};

}  // namespace tilecast::scene_internal
