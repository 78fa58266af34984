// Fuzzes mesh import (worker/scene/mesh_import.cpp: assimp plus tilecast's checks, or for PLY
// tilecast's own reader, ply_reader.cpp) for one file format, chosen at build time by
// TILECAST_FUZZ_MESH_EXTENSION (".obj", ".ply", ...): the input is written to a file with that
// extension, which is how the loader picks the reader. Debian's assimp is not instrumented, so
// coverage guidance comes from tilecast's code and ASan sees assimp's heap use only through
// malloc/free; a crash anywhere is still a finding.
#include <cstdint>
#include <string>

#include "tests/fuzz/fuzz_support.h"
#include "worker/scene/mesh_import.h"

#ifndef TILECAST_FUZZ_MESH_EXTENSION
#error "define TILECAST_FUZZ_MESH_EXTENSION, e.g. \".obj\""
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path mesh_path =
      tilecast::fuzz::ScratchDir() / ("input" TILECAST_FUZZ_MESH_EXTENSION);
  tilecast::fuzz::WriteFile(mesh_path, std::string_view(reinterpret_cast<const char*>(data), size));
  const absl::StatusOr<tilecast::scene_internal::ImportedMesh> imported =
      tilecast::scene_internal::ImportMeshFile(mesh_path, "input" TILECAST_FUZZ_MESH_EXTENSION,
                                               std::filesystem::canonical(mesh_path.parent_path()));
  if (imported.ok()) {
    // What the loader promises its callers: a mesh with triangles whose indices are in range,
    // and one material index per triangle when the file has materials.
    const tilecast::MeshData& mesh = *imported->mesh;
    TILECAST_FUZZ_CHECK(!mesh.triangles.empty(), "accepted mesh without triangles");
    for (const auto& triangle : mesh.triangles) {
      for (const uint32_t index : triangle) {
        TILECAST_FUZZ_CHECK(index < mesh.positions.size(), "index %u of %zu positions", index,
                            mesh.positions.size());
      }
    }
    // One material index per triangle, or none at all (PLY files carry no materials).
    TILECAST_FUZZ_CHECK(imported->triangle_material.empty() ||
                            imported->triangle_material.size() == mesh.triangles.size(),
                        "%zu material indices for %zu triangles",
                        imported->triangle_material.size(), mesh.triangles.size());
    TILECAST_FUZZ_CHECK(!imported->has_own_materials || !imported->triangle_material.empty(),
                        "own materials but no triangle mapped to one");
    for (const uint32_t material : imported->triangle_material) {
      TILECAST_FUZZ_CHECK(material < imported->materials.size(), "material %u of %zu", material,
                          imported->materials.size());
    }
  }
  return 0;
}
