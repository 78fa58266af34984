#include "worker/scene/json_fields.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "worker/scene/status_macros.h"

namespace tilecast::scene_internal {
namespace {

// Levenshtein distance, for "did you mean" hints on misspelt keys.
size_t EditDistance(absl::string_view a, absl::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

}  // namespace

std::string UnknownNameMessage(absl::string_view what, absl::string_view name,
                               std::span<const absl::string_view> allowed) {
  absl::string_view closest;
  size_t closest_distance = std::numeric_limits<size_t>::max();
  for (absl::string_view candidate : allowed) {
    const size_t distance = EditDistance(name, candidate);
    if (distance < closest_distance) {
      closest_distance = distance;
      closest = candidate;
    }
  }
  std::string message = std::string(what);
  // A hint only when it is plausibly a typo, not a different word.
  if (!closest.empty() && closest_distance <= std::max<size_t>(2, name.size() / 2)) {
    absl::StrAppend(&message, " (did you mean \"", closest, "\"?)");
  }
  if (allowed.empty()) {
    absl::StrAppend(&message, "; none are allowed here");
  } else {
    absl::StrAppend(&message, "; expected one of: ", absl::StrJoin(allowed, ", "));
  }
  return message;
}

namespace {

absl::Status WrongType(const Json& value, absl::string_view path, absl::string_view expected) {
  return InvalidAt(path, absl::StrCat("must be ", expected, ", not ", JsonTypeName(value)));
}

}  // namespace

std::string FieldPath(absl::string_view parent, absl::string_view key) {
  if (parent.empty()) return std::string(key);
  return absl::StrCat(parent, ".", key);
}

std::string ElementPath(absl::string_view parent, size_t index) {
  return absl::StrCat(parent, "[", index, "]");
}

absl::Status InvalidAt(absl::string_view path, absl::string_view message) {
  if (path.empty()) return absl::InvalidArgumentError(absl::StrCat("scene: ", message));
  return absl::InvalidArgumentError(absl::StrCat(path, ": ", message));
}

absl::string_view JsonTypeName(const Json& value) {
  switch (value.type()) {
    case Json::value_t::null:
      return "null";
    case Json::value_t::object:
      return "an object";
    case Json::value_t::array:
      return "an array";
    case Json::value_t::string:
      return "a string";
    case Json::value_t::boolean:
      return "a boolean";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float:
      return "a number";
    case Json::value_t::binary:
      return "binary data";
    case Json::value_t::discarded:
      break;
  }
  return "an invalid value";
}

absl::StatusOr<std::string> ReadTypeField(const Json& value, absl::string_view path) {
  if (!value.is_object()) {
    return InvalidAt(path, absl::StrCat("must be an object, not ", JsonTypeName(value)));
  }
  const std::string type_path = FieldPath(path, "type");
  const auto type_it = value.find("type");
  if (type_it == value.end()) return InvalidAt(type_path, "missing required field");
  if (!type_it->is_string()) {
    return InvalidAt(type_path, absl::StrCat("must be a string, not ", JsonTypeName(*type_it)));
  }
  return type_it->get<std::string>();
}

absl::StatusOr<double> ReadNumber(const Json& value, absl::string_view path) {
  if (!value.is_number()) return WrongType(value, path, "a number");
  const double number = value.get<double>();
  if (!std::isfinite(number)) {
    return InvalidAt(path, "must be a finite number (is it too large, such as 1e999?)");
  }
  return number;
}

absl::StatusOr<float> ReadFloat(const Json& value, absl::string_view path) {
  SCENE_ASSIGN_OR_RETURN(const double number, ReadNumber(value, path));
  if (std::abs(number) > std::numeric_limits<float>::max()) {
    return InvalidAt(path, "is too large (must fit a 32-bit float)");
  }
  return static_cast<float>(number);
}

absl::StatusOr<int64_t> ReadInteger(const Json& value, absl::string_view path, int64_t min,
                                    int64_t max) {
  const std::string range = absl::StrCat("in [", min, ", ", max, "]");
  int64_t number = 0;
  if (value.is_number_unsigned()) {
    const uint64_t unsigned_number = value.get<uint64_t>();
    if (unsigned_number > static_cast<uint64_t>(max)) {
      return InvalidAt(path, absl::StrCat("must be ", range, ", got ", unsigned_number));
    }
    number = static_cast<int64_t>(unsigned_number);
  } else if (value.is_number_integer()) {
    number = value.get<int64_t>();
  } else if (value.is_number_float()) {
    const double real = value.get<double>();
    // Beyond +-2^62 the cast below would overflow; such values are out of every range we use.
    if (!std::isfinite(real) || std::trunc(real) != real || std::abs(real) > 4.6e18) {
      return InvalidAt(path, absl::StrCat("must be an integer ", range, ", got ", real));
    }
    number = static_cast<int64_t>(real);
  } else {
    return WrongType(value, path, "an integer");
  }
  if (number < min || number > max) {
    return InvalidAt(path, absl::StrCat("must be ", range, ", got ", number));
  }
  return number;
}

absl::StatusOr<bool> ReadBool(const Json& value, absl::string_view path) {
  if (!value.is_boolean()) return WrongType(value, path, "true or false");
  return value.get<bool>();
}

absl::StatusOr<std::string> ReadString(const Json& value, absl::string_view path) {
  if (!value.is_string()) return WrongType(value, path, "a string");
  return value.get<std::string>();
}

absl::StatusOr<glm::dvec3> ReadVec3(const Json& value, absl::string_view path) {
  if (!value.is_array() || value.size() != 3) {
    if (value.is_array()) {
      return InvalidAt(path, absl::StrCat("must be an array of 3 numbers, not of ", value.size()));
    }
    return WrongType(value, path, "an array of 3 numbers");
  }
  glm::dvec3 vector;
  for (int i = 0; i < 3; ++i) {
    SCENE_ASSIGN_OR_RETURN(vector[i], ReadNumber(value[i], ElementPath(path, i)));
  }
  return vector;
}

absl::StatusOr<Rgb> ReadColor(const Json& value, absl::string_view path) {
  Rgb color;
  if (value.is_number()) {
    SCENE_ASSIGN_OR_RETURN(const float grey, ReadFloat(value, path));
    color = Rgb(grey);
  } else if (value.is_array() && value.size() == 3) {
    for (int i = 0; i < 3; ++i) {
      SCENE_ASSIGN_OR_RETURN(color[i], ReadFloat(value[i], ElementPath(path, i)));
    }
  } else {
    return WrongType(value, path, "an [r, g, b] array or one number (grey)");
  }
  for (int i = 0; i < 3; ++i) {
    if (color[i] < 0.0f) {
      return InvalidAt(value.is_number() ? std::string(path) : ElementPath(path, i),
                       "colour components must be >= 0");
    }
  }
  return color;
}

absl::StatusOr<ObjectReader> ObjectReader::Open(const Json& value, std::string path,
                                                std::span<const absl::string_view> allowed_keys) {
  if (!value.is_object()) return WrongType(value, path, "an object");
  for (const auto& [key, unused] : value.items()) {
    if (std::find(allowed_keys.begin(), allowed_keys.end(), key) == allowed_keys.end()) {
      return InvalidAt(FieldPath(path, key), UnknownNameMessage("unknown key", key, allowed_keys));
    }
  }
  return ObjectReader(value, std::move(path));
}

bool ObjectReader::Has(absl::string_view key) const { return Find(key) != nullptr; }

const Json* ObjectReader::Find(absl::string_view key) const {
  const auto it = object_->find(std::string(key));
  return it == object_->end() ? nullptr : &*it;
}

absl::StatusOr<const Json*> ObjectReader::Require(absl::string_view key) const {
  const Json* value = Find(key);
  if (value == nullptr) return InvalidAt(PathOf(key), "missing required field");
  return value;
}

absl::StatusOr<const Json*> ObjectReader::Lookup(absl::string_view key, Presence presence) const {
  if (presence == Presence::kRequired) return Require(key);
  return Find(key);
}

// Each getter: look the field up, return early when it is absent, else read and store it.
#define SCENE_DEFINE_GETTER(Method, OutType, read_expression)                               \
  absl::Status ObjectReader::Method(absl::string_view key, Presence presence, OutType* out) \
      const {                                                                               \
    SCENE_ASSIGN_OR_RETURN(const Json* value, Lookup(key, presence));                       \
    if (value == nullptr) return absl::OkStatus();                                          \
    SCENE_ASSIGN_OR_RETURN(*out, read_expression);                                          \
    return absl::OkStatus();                                                                \
  }

SCENE_DEFINE_GETTER(GetNumber, double, ReadNumber(*value, PathOf(key)))
SCENE_DEFINE_GETTER(GetFloat, float, ReadFloat(*value, PathOf(key)))
SCENE_DEFINE_GETTER(GetBool, bool, ReadBool(*value, PathOf(key)))
SCENE_DEFINE_GETTER(GetString, std::string, ReadString(*value, PathOf(key)))
SCENE_DEFINE_GETTER(GetVec3, glm::dvec3, ReadVec3(*value, PathOf(key)))
SCENE_DEFINE_GETTER(GetColor, Rgb, ReadColor(*value, PathOf(key)))
#undef SCENE_DEFINE_GETTER

absl::Status ObjectReader::GetInt(absl::string_view key, Presence presence, int64_t min,
                                  int64_t max, int* out) const {
  SCENE_ASSIGN_OR_RETURN(const Json* value, Lookup(key, presence));
  if (value == nullptr) return absl::OkStatus();
  SCENE_ASSIGN_OR_RETURN(const int64_t number, ReadInteger(*value, PathOf(key), min, max));
  *out = static_cast<int>(number);
  return absl::OkStatus();
}

}  // namespace tilecast::scene_internal
