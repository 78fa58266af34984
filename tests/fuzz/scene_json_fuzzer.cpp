// Fuzzes the scene JSON parser (worker/scene: ParseScene) on arbitrary text. The base folder
// holds tiny OBJ, MTL and PLY files, so inputs that name them ("tri.obj", "tri.ply") reach the
// mesh import and material paths too. Any status is fine; a crash, a sanitizer report or an
// exception escaping ParseScene is a finding.
#include <cstdint>
#include <string>

#include "tests/fuzz/fuzz_support.h"
#include "worker/scene/scene_loader.h"

namespace {

const std::filesystem::path& SceneBaseDir() {
  static const std::filesystem::path* dir = [] {
    auto* base = new std::filesystem::path(tilecast::fuzz::ScratchDir() / "scene");
    tilecast::fuzz::WriteFile(*base / "tri.obj",
                              "mtllib tri.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n");
    tilecast::fuzz::WriteFile(*base / "tri.mtl", "newmtl red\nKd 1 0 0\nKs 0.5 0.5 0.5\nNs 10\n");
    tilecast::fuzz::WriteFile(*base / "tri.ply",
                              "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                              "property float y\nproperty float z\nelement face 1\n"
                              "property list uchar int vertex_indices\nend_header\n"
                              "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    return base;
  }();
  return *dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const absl::StatusOr<tilecast::SceneDesc> scene = tilecast::ParseScene(text, SceneBaseDir());
  if (!scene.ok()) {
    TILECAST_FUZZ_CHECK(!scene.status().message().empty(), "a rejection must say why (code %d)",
                        int(scene.status().code()));
  }
  return 0;
}
