// Reads a JSON scene file (docs/scene-format.md) and the meshes it references into a validated
// SceneDesc. Every rejection names the place: "objects[3].radius: must be > 0",
// "mesh \"x.obj\": file not found".
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "worker/core/scene_desc.h"

namespace tilecast {

// Loads `scene_path`; mesh paths inside it resolve relative to the scene file's folder.
// Errors: NOT_FOUND for a missing scene or mesh file, INVALID_ARGUMENT for anything malformed.
absl::StatusOr<SceneDesc> LoadSceneFile(const std::filesystem::path& scene_path);

// Every field of the scene checked as LoadSceneFile checks it, and every mesh file found inside
// the scene's folder, but no mesh imported: what a client checks before uploading, in time that
// does not grow with the meshes. Their contents (and what depends on them: whether an object
// without `material` may use the file's own, whether `"normals": "file"` has any) are checked
// by whoever loads the scene, a worker, whose error fails the job naming the file. Returns the
// scene's defaults. Errors as LoadSceneFile's.
absl::StatusOr<RenderDefaults> CheckSceneFile(const std::filesystem::path& scene_path);

// Only the scene's "image" and "render" objects (the defaults a client fills a job's settings
// from), validated as LoadSceneFile does; nothing else is read and no mesh is imported.
absl::StatusOr<RenderDefaults> LoadSceneDefaults(const std::filesystem::path& scene_path);

// Parses scene JSON text; mesh paths resolve relative to `base_dir`.
absl::StatusOr<SceneDesc> ParseScene(const std::string& json_text,
                                     const std::filesystem::path& base_dir);

// The files a scene needs besides itself (mesh files and what they reference, such as OBJ .mtl
// files), as paths relative to the scene file's folder, without duplicates, in a stable order.
// Used to bundle a scene for upload. Does not load the meshes.
absl::StatusOr<std::vector<std::string>> ListSceneDependencies(
    const std::filesystem::path& scene_path);

}  // namespace tilecast
