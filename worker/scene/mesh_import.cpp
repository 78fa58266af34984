#include "worker/scene/mesh_import.h"

#include <assimp/BaseImporter.h>
#include <assimp/DefaultIOSystem.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "worker/scene/confined_path.h"
#include "worker/scene/mesh_validation.h"
#include "worker/scene/ply_reader.h"
#include "worker/scene/status_macros.h"

namespace tilecast::scene_internal {
namespace {

// No aiProcess_GenSmoothNormals: a file without normals comes out without them, and the scene
// loader generates them on the flattened mesh when the object asks (mesh_normals.h). assimp
// 5.2's generator gives each vertex of an indexed mesh (such as PLY) the normal of whichever face
// wrote it last instead of an average (on a 24x12 PLY sphere, up to 10.5 degrees from the
// sphere's normal, against 1.6 for the same sphere as OBJ), and smooths each aiMesh apart, so
// seams between a file's meshes would show. No aiProcess_PreTransformVertices: node transforms
// are applied below, in double precision.
constexpr unsigned kImportFlags =
    aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_ValidateDataStructure;

// assimp opens the files a mesh pulls in (OBJ mtllib, glTF buffers and images) by itself; this
// file system lets it open files inside the scene's root only, with symlinks resolved. A file
// outside looks missing, exactly like one that does not exist.
class ConfinedIOSystem : public Assimp::DefaultIOSystem {
 public:
  explicit ConfinedIOSystem(std::filesystem::path root) : root_(std::move(root)) {}

  bool Exists(const char* file) const override {
    const std::optional<std::filesystem::path> inside = Inside(file);
    return inside && DefaultIOSystem::Exists(inside->c_str());
  }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    const std::optional<std::filesystem::path> inside = Inside(file);
    return inside ? DefaultIOSystem::Open(inside->c_str(), mode) : nullptr;
  }

 private:
  std::optional<std::filesystem::path> Inside(const char* file) const {
    std::error_code error;
    std::filesystem::path path = std::filesystem::absolute(file, error).lexically_normal();
    if (error || !IsWithin(path, root_)) return std::nullopt;
    absl::StatusOr<ConfinedPath> confined =
        ResolveInsideRoot(root_, {}, path.lexically_relative(root_).generic_string());
    if (!confined.ok()) return std::nullopt;
    return confined->resolved;
  }

  const std::filesystem::path root_;
};

glm::dmat4 ToGlm(const aiMatrix4x4& m) {
  // assimp is row-major (a1 a2 a3 a4 is the first row); glm is indexed [column][row].
  glm::dmat4 out;
  const float* rows[4] = {&m.a1, &m.b1, &m.c1, &m.d1};
  for (int row = 0; row < 4; ++row) {
    for (int column = 0; column < 4; ++column) out[column][row] = rows[row][column];
  }
  return out;
}

// One placement of an aiMesh by the node hierarchy.
struct MeshPlacement {
  unsigned mesh_index;
  glm::dmat4 mesh_to_file;
  bool is_identity;
};

void CollectPlacements(const aiNode& node, const glm::dmat4& parent, bool parent_is_identity,
                       int depth, std::vector<MeshPlacement>* placements) {
  // A cyclic or absurdly deep hierarchy cannot come from a sane file; stop instead of recursing
  // without end.
  if (depth > 256) return;
  const bool node_is_identity = node.mTransformation.IsIdentity();
  const glm::dmat4 transform = node_is_identity ? parent : parent * ToGlm(node.mTransformation);
  const bool is_identity = parent_is_identity && node_is_identity;
  for (unsigned i = 0; i < node.mNumMeshes; ++i) {
    placements->push_back({node.mMeshes[i], transform, is_identity});
  }
  for (unsigned i = 0; i < node.mNumChildren; ++i) {
    if (node.mChildren[i] != nullptr) {
      CollectPlacements(*node.mChildren[i], transform, is_identity, depth + 1, placements);
    }
  }
}

absl::Status CheckColor(const Rgb& color, absl::string_view subject, absl::string_view material,
                        absl::string_view what) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(color[i]) || color[i] < 0.0f) {
      return absl::InvalidArgumentError(absl::StrCat(subject, ": material \"", material,
                                                     "\": ", what, " must be finite and >= 0"));
    }
  }
  return absl::OkStatus();
}

// Kd -> diffuse, Ks -> specular, Ns -> shininess, Ka -> ambient, Ke -> emission (OBJ/MTL names;
// assimp maps other formats' equivalents, e.g. glTF baseColorFactor, to the same keys).
absl::StatusOr<MaterialDesc> ConvertMaterial(const aiMaterial& source, std::string name,
                                             absl::string_view subject) {
  MaterialDesc material;
  material.name = std::move(name);
  const auto read_color = [&source](const char* key, unsigned type, unsigned index, Rgb* out) {
    aiColor3D color;
    if (source.Get(key, type, index, color) == AI_SUCCESS) *out = Rgb(color.r, color.g, color.b);
  };
  read_color(AI_MATKEY_COLOR_DIFFUSE, &material.diffuse);
  read_color(AI_MATKEY_COLOR_SPECULAR, &material.specular);
  read_color(AI_MATKEY_COLOR_AMBIENT, &material.ambient);
  read_color(AI_MATKEY_COLOR_EMISSIVE, &material.emission);
  float shininess = 0.0f;
  if (source.Get(AI_MATKEY_SHININESS, shininess) == AI_SUCCESS) material.shininess = shininess;

  SCENE_RETURN_IF_ERROR(CheckColor(material.diffuse, subject, material.name, "diffuse (Kd)"));
  // A reflectance: above 1 a surface would reflect more light than reaches it.
  if (std::max({material.diffuse.r, material.diffuse.g, material.diffuse.b}) > 1.0f) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": material \"", material.name,
                                                   "\": diffuse (Kd) must be in [0, 1]"));
  }
  SCENE_RETURN_IF_ERROR(CheckColor(material.specular, subject, material.name, "specular (Ks)"));
  SCENE_RETURN_IF_ERROR(CheckColor(material.ambient, subject, material.name, "ambient (Ka)"));
  SCENE_RETURN_IF_ERROR(CheckColor(material.emission, subject, material.name, "emission (Ke)"));
  if (!std::isfinite(material.shininess) || material.shininess < 0.0f) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": material \"", material.name,
                                                   "\": shininess (Ns) must be finite and >= 0"));
  }
  return material;
}

// Where a mesh file's texture images resolve: inside the scene's folder `root`, relative to
// the mesh file's own folder `mesh_folder` (given relative to the root).
struct TextureFiles {
  const std::filesystem::path& root;
  std::filesystem::path mesh_folder;
};

absl::StatusOr<TextureWrap> ConvertWrap(aiTextureMapMode mode, absl::string_view subject,
                                        absl::string_view material) {
  switch (mode) {
    case aiTextureMapMode_Wrap:
      return TextureWrap::kRepeat;
    case aiTextureMapMode_Clamp:
      return TextureWrap::kClamp;
    case aiTextureMapMode_Mirror:
      return TextureWrap::kMirror;
    default:
      return absl::InvalidArgumentError(
          absl::StrCat(subject, ": material \"", material,
                       "\": its base colour texture has a wrap mode (decal) tilecast does not "
                       "support; use repeat, clamp or mirror"));
  }
}

// The material's base colour texture (glTF baseColorTexture, MTL map_Kd), if it has one, as
// `material`'s diffuse_image: the image times the material's diffuse colour (glTF
// baseColorFactor, MTL Kd), in sRGB as both formats define it.
absl::Status ImportDiffuseTexture(const aiScene& scene, const aiMaterial& source,
                                  const TextureFiles& files, absl::string_view subject,
                                  MaterialDesc* material) {
  aiTextureType type = aiTextureType_DIFFUSE;
  if (source.GetTextureCount(type) == 0) type = aiTextureType_BASE_COLOR;
  if (source.GetTextureCount(type) == 0) return absl::OkStatus();
  aiString path;
  unsigned uv_index = 0;
  aiTextureMapMode map_modes[3] = {aiTextureMapMode_Wrap, aiTextureMapMode_Wrap,
                                   aiTextureMapMode_Wrap};
  if (source.GetTexture(type, 0, &path, nullptr, &uv_index, nullptr, nullptr, map_modes) !=
      AI_SUCCESS) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": material \"", material->name,
                                                   "\": its base colour texture cannot be read"));
  }
  // Only the first UV set is imported (TEXCOORD_0, OBJ vt).
  if (uv_index != 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        subject, ": material \"", material->name, "\": its base colour texture reads UV set ",
        uv_index, " (TEXCOORD_", uv_index, "); tilecast reads TEXCOORD_0 only"));
  }
  ImageTexture texture;
  SCENE_ASSIGN_OR_RETURN(texture.wrap, ConvertWrap(map_modes[0], subject, material->name));
  SCENE_ASSIGN_OR_RETURN(const TextureWrap wrap_t,
                         ConvertWrap(map_modes[1], subject, material->name));
  if (wrap_t != texture.wrap) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": material \"", material->name,
                     "\": its base colour texture wraps u and v differently; tilecast needs one "
                     "wrap mode for both"));
  }
  texture.factor = material->diffuse;
  texture.color_space = TextureColorSpace::kSrgb;
  if (const aiTexture* embedded = scene.GetEmbeddedTexture(path.C_Str())) {
    if (embedded->mHeight != 0 || embedded->pcData == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat(subject, ": material \"", material->name,
                       "\": its embedded texture is raw texels; tilecast reads embedded image "
                       "files (PNG, JPEG) only"));
    }
    texture.encoded = std::make_shared<const std::string>(
        reinterpret_cast<const char*>(embedded->pcData), size_t(embedded->mWidth));
    texture.encoded_extension =
        absl::StrCat(".", absl::AsciiStrToLower(std::string(embedded->achFormatHint)));
    texture.name = absl::StrCat(subject, ": embedded image ", path.C_Str());
  } else {
    const std::string written = path.C_Str();
    absl::StatusOr<ConfinedPath> confined =
        ResolveInsideRoot(files.root, files.mesh_folder, written);
    if (!confined.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(subject, ": material \"", material->name,
                                                     "\": texture image ",
                                                     confined.status().message()));
    }
    std::error_code error;
    if (!std::filesystem::is_regular_file(confined->resolved, error)) {
      return absl::NotFoundError(
          absl::StrCat(subject, ": material \"", material->name, "\": texture image \"", written,
                       "\": file not found (resolved to ", confined->resolved.string(), ")"));
    }
    texture.file = confined->resolved;
    texture.name = absl::StrCat("\"", confined->lexical.generic_string(), "\"");
  }
  material->diffuse_image = std::move(texture);
  return absl::OkStatus();
}

absl::Status ImportMaterials(const aiScene& scene, absl::string_view mesh_name,
                             absl::string_view subject, const TextureFiles& texture_files,
                             const std::vector<unsigned>& file_material_per_triangle,
                             ImportedMesh* imported) {
  // Only materials that some triangle uses, in the file's order.
  std::map<unsigned, uint32_t> used;  // File material index -> index in imported->materials.
  for (const unsigned file_index : file_material_per_triangle) used.emplace(file_index, 0);
  std::set<std::string> taken_names;
  for (auto& [file_index, local_index] : used) {
    if (file_index >= scene.mNumMaterials || scene.mMaterials[file_index] == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat(subject, ": a mesh uses material ", file_index, ", which is missing"));
    }
    const aiMaterial& source = *scene.mMaterials[file_index];
    std::string material_name = source.GetName().C_Str();
    if (material_name != AI_DEFAULT_MATERIAL_NAME) imported->has_own_materials = true;
    if (material_name.empty()) material_name = absl::StrCat("material", file_index);
    // Names identify materials in the scene, so two file materials must not share one.
    if (!taken_names.insert(material_name).second) {
      absl::StrAppend(&material_name, "#", file_index);
      taken_names.insert(material_name);
    }
    SCENE_ASSIGN_OR_RETURN(
        MaterialDesc material,
        ConvertMaterial(source, absl::StrCat(mesh_name, ":", material_name), subject));
    SCENE_RETURN_IF_ERROR(ImportDiffuseTexture(scene, source, texture_files, subject, &material));
    local_index = static_cast<uint32_t>(imported->materials.size());
    imported->materials.push_back(std::move(material));
  }
  imported->triangle_material.reserve(file_material_per_triangle.size());
  for (const unsigned file_index : file_material_per_triangle) {
    imported->triangle_material.push_back(used.at(file_index));
  }
  return absl::OkStatus();
}

// Debian's assimp 5.2 trusts a header field it should not (found by tests/fuzz): a GLB chunk
// length is allocated before it is compared with the file (0xffffffff asks for 4 GiB). It is
// checked here first. (PLY files, whose headers it trusted too, no longer reach assimp.)
absl::Status CheckGlbHeader(const std::filesystem::path& path, absl::string_view subject) {
  std::error_code error;
  const uintmax_t file_size = std::filesystem::file_size(path, error);
  if (error) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": cannot be read: ", error.message()));
  }
  std::ifstream in(path, std::ios::binary);
  unsigned char header[20] = {};
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  if (in.gcount() < std::streamsize(sizeof(header))) return absl::OkStatus();  // assimp rejects it.
  uint32_t total_length = 0, json_length = 0;
  std::memcpy(&total_length, header + 8, sizeof(total_length));  // Little-endian, as the file.
  std::memcpy(&json_length, header + 12, sizeof(json_length));
  if (total_length > file_size || json_length > file_size - sizeof(header)) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": GLB header gives lengths ",
                                                   total_length, " and ", json_length,
                                                   " for a file of ", file_size, " bytes"));
  }
  return absl::OkStatus();
}

}  // namespace

// assimp 5.2's ReadFile takes the one importer that claims a file's extension without looking at
// the contents. When several claim it (.glb and .gltf: its glTF 1 and glTF 2 importers) and none
// recognises the contents, it tries every other importer on them, so a file named .glb can reach
// any of its forty parsers; one of those reads past the end of a 12-byte text file (found by
// tests/fuzz/mesh_glb). This refuses exactly that case, so only an importer of the file's own
// format ever reads it, and nothing ReadFile would read by its extension is refused.
absl::Status RefuseFormatSniffing(const Assimp::Importer& importer,
                                  const std::filesystem::path& path, const std::string& extension,
                                  absl::string_view subject) {
  const std::string bare = extension.substr(1);  // GetExtensionList has no dots.
  std::vector<Assimp::BaseImporter*> claimants;
  for (size_t i = 0; i < importer.GetImporterCount(); ++i) {
    Assimp::BaseImporter* candidate = importer.GetImporter(i);
    std::set<std::string> extensions;
    candidate->GetExtensionList(extensions);
    if (extensions.count(bare) != 0) claimants.push_back(candidate);
  }
  if (claimants.size() == 1) return absl::OkStatus();
  for (const Assimp::BaseImporter* claimant : claimants) {
    if (claimant->CanRead(path.string(), importer.GetIOHandler(), true)) return absl::OkStatus();
  }
  return absl::InvalidArgumentError(
      absl::StrCat(subject, ": is not a ", bare, " file (its contents are not that format)"));
}

absl::StatusOr<ImportedMesh> ImportMeshFile(const std::filesystem::path& resolved_path,
                                            absl::string_view mesh_name,
                                            const std::filesystem::path& root) {
  const std::string subject = MeshSubject(mesh_name);
  const std::string extension = absl::AsciiStrToLower(resolved_path.extension().string());
  if (extension == ".ply") {
    // tilecast's own reader (ply_reader.h): PLY pulls in no other files and has no materials.
    SCENE_ASSIGN_OR_RETURN(MeshData read, ReadPlyFile(resolved_path, subject));
    read.name = std::string(mesh_name);
    SCENE_RETURN_IF_ERROR(ValidateMeshData(read, subject));
    ImportedMesh imported;
    imported.mesh = std::make_shared<MeshData>(std::move(read));
    return imported;
  }
  Assimp::Importer importer;
  importer.SetIOHandler(new ConfinedIOSystem(root));  // The importer owns it.
  if (extension.empty() || !importer.IsExtensionSupported(extension)) {
    return absl::InvalidArgumentError(absl::StrCat(
        subject, ": unknown mesh format \"", extension,
        "\": assimp cannot read it (supported formats include .obj, .ply, .gltf, .glb, .stl)"));
  }
  if (extension == ".glb") SCENE_RETURN_IF_ERROR(CheckGlbHeader(resolved_path, subject));
  SCENE_RETURN_IF_ERROR(RefuseFormatSniffing(importer, resolved_path, extension, subject));
  // Two passes: read and validate, then post-process. assimp 5.2's triangulation asserts, and
  // aborts the whole process, when a mesh claims polygons (mPrimitiveTypes) that none of its
  // faces has, which its PLY reader leaves behind on malformed files (found by
  // tests/fuzz/mesh_ply); the claim is recomputed from the faces in between.
  const aiScene* read = importer.ReadFile(resolved_path.string(), aiProcess_ValidateDataStructure);
  if (read == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": cannot be read: ", importer.GetErrorString()));
  }
  for (unsigned m = 0; m < read->mNumMeshes; ++m) {
    aiMesh* mesh =
        read->mMeshes[m];  // The importer owns the scene; ReadFile only hands it out const.
    unsigned types = 0;
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const unsigned n = mesh->mFaces[f].mNumIndices;
      types |= n == 1   ? aiPrimitiveType_POINT
               : n == 2 ? aiPrimitiveType_LINE
               : n == 3 ? aiPrimitiveType_TRIANGLE
                        : aiPrimitiveType_POLYGON;
    }
    mesh->mPrimitiveTypes = types;
  }
  const aiScene* scene = importer.ApplyPostProcessing(kImportFlags);
  if (scene == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": cannot be read: ", importer.GetErrorString()));
  }
  if ((scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0 || scene->mRootNode == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": contains no triangle meshes"));
  }

  std::vector<MeshPlacement> placements;
  CollectPlacements(*scene->mRootNode, glm::dmat4(1.0), true, 0, &placements);

  // Raw file coordinates are checked before transforming, so that one NaN counts once rather
  // than spreading into every coordinate a transform mixes it with.
  std::set<unsigned> used_meshes;
  bool every_mesh_has_normals = true;
  bool every_mesh_has_uvs = true;
  uint64_t vertex_total = 0;
  for (const MeshPlacement& placement : placements) {
    if (placement.mesh_index >= scene->mNumMeshes ||
        scene->mMeshes[placement.mesh_index] == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat(subject, ": a node refers to missing mesh ", placement.mesh_index));
    }
    const aiMesh& mesh = *scene->mMeshes[placement.mesh_index];
    if (!mesh.HasPositions()) {
      return absl::InvalidArgumentError(absl::StrCat(subject, ": a mesh has no vertex positions"));
    }
    vertex_total += mesh.mNumVertices;
    every_mesh_has_normals = every_mesh_has_normals && mesh.HasNormals();
    every_mesh_has_uvs = every_mesh_has_uvs && mesh.HasTextureCoords(0);
    used_meshes.insert(placement.mesh_index);
  }
  if (vertex_total > std::numeric_limits<uint32_t>::max()) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": has ", vertex_total, " vertices, more than 32-bit indices allow"));
  }
  size_t bad_coordinates = 0;
  for (const unsigned mesh_index : used_meshes) {
    const aiMesh& mesh = *scene->mMeshes[mesh_index];
    for (unsigned v = 0; v < mesh.mNumVertices; ++v) {
      const aiVector3D& p = mesh.mVertices[v];
      bad_coordinates += (IsValidCoordinate(p.x) ? 0 : 1) + (IsValidCoordinate(p.y) ? 0 : 1) +
                         (IsValidCoordinate(p.z) ? 0 : 1);
    }
  }
  SCENE_RETURN_IF_ERROR(BadCoordinatesError(subject, bad_coordinates));

  ImportedMesh imported;
  imported.mesh = std::make_shared<MeshData>();
  MeshData& out = *imported.mesh;
  out.name = std::string(mesh_name);
  out.positions.reserve(vertex_total);
  // A file where only some meshes have normals cannot have one normal per vertex: drop them all.
  const bool keep_normals = every_mesh_has_normals && !placements.empty();
  if (keep_normals) out.normals.reserve(vertex_total);
  // TEXCOORD_0 (glTF), vt (OBJ): the first UV set, kept only when every mesh has one.
  const bool keep_uvs = every_mesh_has_uvs && !placements.empty();
  if (keep_uvs) out.uvs.reserve(vertex_total);
  std::vector<unsigned> file_material_per_triangle;

  for (const MeshPlacement& placement : placements) {
    const aiMesh& mesh = *scene->mMeshes[placement.mesh_index];
    const uint32_t base = static_cast<uint32_t>(out.positions.size());
    const glm::dmat3 normal_matrix =
        glm::transpose(glm::inverse(glm::dmat3(placement.mesh_to_file)));
    // A mirroring transform turns the winding around; swap two corners to keep faces facing out.
    const bool mirrors = glm::determinant(glm::dmat3(placement.mesh_to_file)) < 0.0;
    for (unsigned v = 0; v < mesh.mNumVertices; ++v) {
      const aiVector3D& p = mesh.mVertices[v];
      if (placement.is_identity) {
        out.positions.emplace_back(p.x, p.y, p.z);
      } else {
        out.positions.emplace_back(placement.mesh_to_file * glm::dvec4(p.x, p.y, p.z, 1.0));
      }
      if (keep_uvs) {
        const aiVector3D& uv = mesh.mTextureCoords[0][v];
        out.uvs.emplace_back(uv.x, uv.y);
      }
      if (keep_normals) {
        const aiVector3D& n = mesh.mNormals[v];
        if (placement.is_identity) {
          out.normals.emplace_back(n.x, n.y, n.z);
        } else {
          const glm::dvec3 transformed = normal_matrix * glm::dvec3(n.x, n.y, n.z);
          const double length = glm::length(transformed);
          out.normals.emplace_back(length > 0.0 ? transformed / length : transformed);
        }
      }
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      // Points and lines survive triangulation; they are not surfaces, so they are skipped.
      if (face.mNumIndices != 3) continue;
      for (unsigned corner = 0; corner < 3; ++corner) {
        if (face.mIndices[corner] >= mesh.mNumVertices) {
          return absl::InvalidArgumentError(
              absl::StrCat(subject, ": face ", f, " uses vertex index ", face.mIndices[corner],
                           ", out of range for ", mesh.mNumVertices, " vertices"));
        }
      }
      std::array<uint32_t, 3> triangle = {base + face.mIndices[0], base + face.mIndices[1],
                                          base + face.mIndices[2]};
      if (mirrors) std::swap(triangle[1], triangle[2]);
      out.triangles.push_back(triangle);
      file_material_per_triangle.push_back(mesh.mMaterialIndex);
    }
  }
  // Also catches coordinates that a node transform pushed out of range.
  SCENE_RETURN_IF_ERROR(ValidateMeshData(out, subject));
  SCENE_RETURN_IF_ERROR(ImportMaterials(
      *scene, mesh_name, subject,
      TextureFiles{root, std::filesystem::path(std::string(mesh_name)).parent_path()},
      file_material_per_triangle, &imported));
  return imported;
}

}  // namespace tilecast::scene_internal
