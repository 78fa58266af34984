// Content addresses: SHA-256 of files and of scene bundles (the coordinator's blob store and the
// workers' file cache are keyed by them).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "tilecast/v1/types.pb.h"

namespace tilecast::rpc {

// Lowercase hex SHA-256.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void Update(const void* data, size_t size);
  std::string HexDigest();  // Finalises; call once.

 private:
  void* ctx_;
};
std::string Sha256Hex(std::string_view bytes);
absl::StatusOr<std::string> Sha256File(const std::filesystem::path& path);
bool IsHexDigest(std::string_view digest);
// Equality whose time depends only on the sizes, not on where the bytes first differ (for
// comparing credential hashes).
bool ConstantTimeEquals(std::string_view a, std::string_view b);

// The bundle digest: SHA-256 over "scene_path\n" then "path\0digest\0size\n" per file, sorted by
// path. Independent of the order of `files`.
std::string BundleDigest(const v1::SceneBundle& bundle);

}  // namespace tilecast::rpc
