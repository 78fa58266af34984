// Strict, path-aware reading of JSON values for the scene loader. Every error is
// INVALID_ARGUMENT with a message that starts with the JSON path of the offending value, such as
// "objects[3].radius: must be > 0".
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "worker/core/scene_desc.h"

namespace tilecast::scene_internal {

using Json = nlohmann::json;

// "camera" + "eye" -> "camera.eye"; the root's fields have no prefix.
std::string FieldPath(absl::string_view parent, absl::string_view key);
// "objects" + 3 -> "objects[3]".
std::string ElementPath(absl::string_view parent, size_t index);

// INVALID_ARGUMENT "<path>: <message>".
absl::Status InvalidAt(absl::string_view path, absl::string_view message);

// "unknown key (did you mean \"eye\"?); allowed keys: ...", for `key` at some path.
std::string UnknownNameMessage(absl::string_view what, absl::string_view name,
                               std::span<const absl::string_view> allowed);

// "a string", "an array", ... for messages such as "must be a number, not a string".
absl::string_view JsonTypeName(const Json& value);

// The "type" string of a polymorphic object (light, scene object). It is read before the strict
// key check because the type decides which other keys are allowed. `value` must be an object.
absl::StatusOr<std::string> ReadTypeField(const Json& value, absl::string_view path);

// Value readers. All numbers must be finite (1e999 parses to infinity and is rejected).
absl::StatusOr<double> ReadNumber(const Json& value, absl::string_view path);
// A number that also fits a float (colours, intensities, material scalars).
absl::StatusOr<float> ReadFloat(const Json& value, absl::string_view path);
// An integer in [min, max]; integral floats such as 640.0 are accepted, as JSON Schema does.
absl::StatusOr<int64_t> ReadInteger(const Json& value, absl::string_view path, int64_t min,
                                    int64_t max);
absl::StatusOr<bool> ReadBool(const Json& value, absl::string_view path);
absl::StatusOr<std::string> ReadString(const Json& value, absl::string_view path);
// [x, y, z].
absl::StatusOr<glm::dvec3> ReadVec3(const Json& value, absl::string_view path);
// [r, g, b] or one number meaning grey; every component >= 0.
absl::StatusOr<Rgb> ReadColor(const Json& value, absl::string_view path);

enum class Presence { kOptional, kRequired };

// A JSON object whose keys have been checked against the allowed set. The Get* methods read one
// field: a missing optional field leaves *out unchanged (so it keeps its default), a missing
// required one is "<path>.<key>: missing required field".
class ObjectReader {
 public:
  // Fails unless `value` is an object whose keys are all in `allowed_keys`; an unknown key is
  // reported at its own path, with the closest allowed key as a suggestion.
  static absl::StatusOr<ObjectReader> Open(const Json& value, std::string path,
                                           std::span<const absl::string_view> allowed_keys);
  static absl::StatusOr<ObjectReader> Open(const Json& value, std::string path,
                                           std::initializer_list<absl::string_view> allowed_keys) {
    return Open(value, std::move(path),
                std::span<const absl::string_view>(allowed_keys.begin(), allowed_keys.size()));
  }

  const std::string& path() const { return path_; }
  const Json& json() const { return *object_; }
  std::string PathOf(absl::string_view key) const { return FieldPath(path_, key); }
  bool Has(absl::string_view key) const;
  // The field's value, or nullptr when absent.
  const Json* Find(absl::string_view key) const;
  absl::StatusOr<const Json*> Require(absl::string_view key) const;

  absl::Status GetNumber(absl::string_view key, Presence presence, double* out) const;
  absl::Status GetFloat(absl::string_view key, Presence presence, float* out) const;
  absl::Status GetInt(absl::string_view key, Presence presence, int64_t min, int64_t max,
                      int* out) const;
  absl::Status GetBool(absl::string_view key, Presence presence, bool* out) const;
  absl::Status GetString(absl::string_view key, Presence presence, std::string* out) const;
  absl::Status GetVec3(absl::string_view key, Presence presence, glm::dvec3* out) const;
  absl::Status GetColor(absl::string_view key, Presence presence, Rgb* out) const;

 private:
  ObjectReader(const Json& object, std::string path) : object_(&object), path_(std::move(path)) {}
  // Returns nullptr for an absent optional field, an error for an absent required one.
  absl::StatusOr<const Json*> Lookup(absl::string_view key, Presence presence) const;

  const Json* object_;
  std::string path_;
};

}  // namespace tilecast::scene_internal
