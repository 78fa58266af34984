// PLY meshes (ascii, binary_little_endian and binary_big_endian 1.0) read by tilecast itself
// rather than through assimp: one pass over the file's bytes straight into MeshData's arrays,
// with every count checked against the bytes left before anything is allocated (the format of
// the large scanned and generated meshes a farm is given; assimp's reader took 2 s per million
// triangles and crashed on malformed binary files, bench/results/fuzz.md).
//
// What is read: the `vertex` element's x, y, z (any scalar type), nx, ny, nz when all three are
// there, and the first of the UV pairs u/v, s/t, texture_u/texture_v, texture_s/texture_t; the
// `face` element's list `vertex_indices` (or `vertex_index`). Faces of fewer than 3 corners are
// not surfaces and are skipped; polygons become fans from their first corner (exact for convex
// ones). Every other element and property is skipped. PLY carries no materials.
#pragma once

#include <filesystem>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "worker/core/scene_desc.h"

namespace tilecast::scene_internal {

// `bytes`: a whole PLY file. `subject` starts every message (`mesh "x.ply"`). INVALID_ARGUMENT
// naming the header line, element or face at fault. The mesh is not yet checked by
// ValidateMeshData (coordinates in range), which the caller runs.
absl::StatusOr<MeshData> ParsePly(std::string_view bytes, absl::string_view subject);

// The file at `path`, read whole, then ParsePly.
absl::StatusOr<MeshData> ReadPlyFile(const std::filesystem::path& path, absl::string_view subject);

}  // namespace tilecast::scene_internal
