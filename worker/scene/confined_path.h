// Confines the files a scene reads to its own folder (the scene's root): a scene that came from
// a bundle may read only files of that bundle, never the worker's other files. Checked for the
// mesh files a scene names, the files a mesh file pulls in (OBJ mtllib, glTF URIs: through the
// importer's file system, see mesh_import.cpp) and by ListSceneDependencies, so the CLI refuses
// at submit what a worker would refuse.
#pragma once

#include <filesystem>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace tilecast::scene_internal {

// `dir` made absolute with every symlink resolved, so that prefixes compare.
std::filesystem::path CanonicalRoot(const std::filesystem::path& dir);

// True when `path` (absolute, normal) is `root` or lies below it, compared part by part.
bool IsWithin(const std::filesystem::path& path, const std::filesystem::path& root);

struct ConfinedPath {
  std::filesystem::path lexical;   // Relative to the root, normal: the name in the bundle.
  std::filesystem::path resolved;  // Absolute, inside the root, every symlink resolved.
};

// Resolves `written`, a path as written in a scene or mesh file relative to the folder `from`
// (given relative to `root`, empty for the root itself), to a file inside `root`. Refused:
// absolute paths, '..' leading out, NUL or '\', and symlinks whose target lies outside. The
// walk reads symlinks inside the root only and never looks at anything outside it, so the answer
// is the same whether or not an outside target exists. The file itself need not exist.
// Error: INVALID_ARGUMENT `"<written>" must be a relative path inside the scene's folder`.
absl::StatusOr<ConfinedPath> ResolveInsideRoot(const std::filesystem::path& root,
                                               const std::filesystem::path& from,
                                               absl::string_view written);

}  // namespace tilecast::scene_internal
