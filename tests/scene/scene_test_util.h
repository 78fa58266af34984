// Helpers for the scene loader tests: temp directories, a minimal valid scene to vary, and
// status assertions that check both the code and the JSON path the message starts with.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/match.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::testing {

using nlohmann::json;

// The source checkout: shipped scenes/ and docs/, and the test fixtures in tests/scene/fixtures.
inline std::filesystem::path SourceDir() { return TILECAST_SOURCE_DIR; }

// A fresh directory under the system temp folder, removed with everything in it at the end.
class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "tilecast_scene_test_XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) ADD_FAILURE() << "mkdtemp failed";
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

  // Writes `contents` to `relative` (creating folders) and returns the full path.
  std::filesystem::path Write(const std::filesystem::path& relative,
                              const std::string& contents) const {
    const std::filesystem::path full = path_ / relative;
    std::filesystem::create_directories(full.parent_path());
    std::ofstream out(full, std::ios::binary);
    out << contents;
    return full;
  }

  std::filesystem::path Copy(const std::filesystem::path& source,
                             const std::filesystem::path& relative) const {
    const std::filesystem::path full = path_ / relative;
    std::filesystem::create_directories(full.parent_path());
    std::filesystem::copy_file(source, full, std::filesystem::copy_options::overwrite_existing);
    return full;
  }

 private:
  std::filesystem::path path_;
};

// The smallest valid scene: a camera and one material, "white".
inline json MinimalScene() {
  return json{{"camera", {{"eye", {0, 0, 5}}, {"look_at", {0, 0, 0}}}},
              {"materials", {{"white", {{"diffuse", 0.8}}}}}};
}

inline json Sphere(json center = {0, 0, 0}, double radius = 1.0) {
  return json{{"type", "sphere"}, {"center", center}, {"radius", radius}, {"material", "white"}};
}

inline absl::StatusOr<SceneDesc> Parse(const json& scene,
                                       const std::filesystem::path& base_dir = ".") {
  return ParseScene(scene.dump(), base_dir);
}

// Passes when `status` has `code` and its message starts with `path_prefix` (the JSON path of
// the offending field) and contains `fragment`.
inline ::testing::AssertionResult HasError(const absl::Status& status, absl::StatusCode code,
                                           const std::string& path_prefix,
                                           const std::string& fragment = "") {
  if (status.code() != code || !absl::StartsWith(status.message(), path_prefix) ||
      !absl::StrContains(status.message(), fragment)) {
    return ::testing::AssertionFailure()
           << "got " << status << "; want code " << absl::StatusCodeToString(code)
           << ", message starting with \"" << path_prefix << "\" containing \"" << fragment << "\"";
  }
  return ::testing::AssertionSuccess();
}

inline ::testing::AssertionResult IsInvalidAt(const json& scene, const std::string& path_prefix,
                                              const std::string& fragment = "") {
  return HasError(Parse(scene).status(), absl::StatusCode::kInvalidArgument, path_prefix, fragment);
}

}  // namespace tilecast::testing
