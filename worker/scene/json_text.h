// Parses JSON text into a DOM, reporting syntax errors with line and column, and (for scene
// files) rejecting duplicate keys, which nlohmann::json would otherwise resolve silently by
// keeping the last one.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace tilecast::scene_internal {

enum class DuplicateKeys { kReject, kKeepLast };

// INVALID_ARGUMENT on malformed text: "JSON syntax error at line 3, column 7: ..."; on a number
// too large for a double: "camera.vfov_deg: number 1e999 is out of range ..."; on a repeated key
// (kReject): "camera.eye: duplicate key".
absl::StatusOr<nlohmann::json> ParseJsonText(absl::string_view text,
                                             DuplicateKeys duplicates = DuplicateKeys::kReject);

// Reads a whole file. NOT_FOUND "<what> not found: <path> (resolved to <absolute path>)" when
// it does not exist, INVALID_ARGUMENT when it is not a regular file.
absl::StatusOr<std::string> ReadWholeFile(const std::filesystem::path& path,
                                          absl::string_view what);

}  // namespace tilecast::scene_internal
