// Fuzzes the scene dependency scanner (worker/scene/scene_dependencies.cpp), which reads OBJ
// mtllib lines, glTF/GLB buffer and image URIs, and the scene's mesh list without importing.
// The first input byte picks what the rest is: an OBJ, a .gltf, a .glb (each named by a fixed
// scene), or the scene JSON itself. The folder holds a few files for references to find.
#include <algorithm>
#include <cstdint>
#include <string>

#include "tests/fuzz/fuzz_support.h"
#include "worker/scene/scene_loader.h"

namespace {

namespace fs = std::filesystem;

const fs::path& DependencyDir() {
  static const fs::path* dir = [] {
    auto* created = new fs::path(tilecast::fuzz::ScratchDir() / "deps");
    tilecast::fuzz::WriteFile(*created / "a.mtl", "newmtl a\nKd 1 1 1\n");
    tilecast::fuzz::WriteFile(*created / "buf.bin", std::string(36, '\0'));
    tilecast::fuzz::WriteFile(*created / "tex" / "img 1.png", "not really a png");
    return created;
  }();
  return *dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const fs::path& dir = DependencyDir();
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  const fs::path scene_path = dir / "scene.json";
  static constexpr const char* kMeshNames[] = {"mesh.obj", "mesh.gltf", "mesh.glb"};
  const int mode = data[0] % 4;
  if (mode < 3) {
    tilecast::fuzz::WriteFile(dir / kMeshNames[mode], rest);
    tilecast::fuzz::WriteFile(
        scene_path,
        std::string(R"({"objects": [{"type": "mesh", "file": ")") + kMeshNames[mode] + "\"}]}");
  } else {
    tilecast::fuzz::WriteFile(scene_path, rest);
  }
  const absl::StatusOr<std::vector<std::string>> dependencies =
      tilecast::ListSceneDependencies(scene_path);
  if (!dependencies.ok()) return 0;
  // The documented result: sorted, without duplicates, and only files that exist.
  TILECAST_FUZZ_CHECK(
      std::is_sorted(dependencies->begin(), dependencies->end()) &&
          std::adjacent_find(dependencies->begin(), dependencies->end()) == dependencies->end(),
      "dependencies not sorted and unique");
  for (const std::string& dependency : *dependencies) {
    std::error_code error;
    TILECAST_FUZZ_CHECK(fs::is_regular_file(dir / dependency, error),
                        "listed dependency \"%s\" is not a file", dependency.c_str());
  }
  return 0;
}
