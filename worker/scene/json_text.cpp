#include "worker/scene/json_text.h"

#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "worker/scene/json_fields.h"

namespace tilecast::scene_internal {
namespace {

struct LineColumn {
  size_t line = 1;
  size_t column = 1;
};

// nlohmann reports the byte offset just past the character where parsing stopped.
LineColumn LocateByte(absl::string_view text, size_t byte_offset) {
  LineColumn location;
  const size_t end = std::min(byte_offset > 0 ? byte_offset - 1 : 0, text.size());
  for (size_t i = 0; i < end; ++i) {
    if (text[i] == '\n') {
      ++location.line;
      location.column = 1;
    } else {
      ++location.column;
    }
  }
  return location;
}

// nlohmann's message is "[json.exception.parse_error.101] parse error at line 1, column 2:
// syntax error while ..."; keep the part after the position, which we print ourselves.
std::string ParseErrorDetail(const std::string& what) {
  const size_t column = what.find("column ");
  if (column != std::string::npos) {
    const size_t colon = what.find(": ", column);
    if (colon != std::string::npos) return what.substr(colon + 2);
  }
  const size_t bracket = what.find("] ");
  return bracket == std::string::npos ? what : what.substr(bracket + 2);
}

// A SAX handler that builds the DOM like nlohmann's own, but knows the JSON path of the value
// being parsed, so that errors can name it.
class PathTrackingDomBuilder {
 public:
  using Json = nlohmann::json;

  PathTrackingDomBuilder(absl::string_view text, DuplicateKeys duplicates)
      : text_(text), duplicates_(duplicates) {}

  Json TakeResult() { return std::move(root_); }
  absl::Status TakeError() { return std::move(error_); }

  bool null() { return AddValue(nullptr); }
  bool boolean(bool value) { return AddValue(value); }
  bool number_integer(Json::number_integer_t value) { return AddValue(value); }
  bool number_unsigned(Json::number_unsigned_t value) { return AddValue(value); }
  bool number_float(Json::number_float_t value, const Json::string_t&) { return AddValue(value); }
  bool string(Json::string_t& value) { return AddValue(std::move(value)); }
  bool binary(Json::binary_t& value) { return AddValue(Json::binary(std::move(value))); }

  bool start_object(size_t) { return OpenContainer(Json::object(), /*is_array=*/false); }
  bool end_object() { return CloseContainer(); }
  bool start_array(size_t) { return OpenContainer(Json::array(), /*is_array=*/true); }
  bool end_array() { return CloseContainer(); }

  bool key(Json::string_t& key) {
    Frame& frame = open_.back();
    if (duplicates_ == DuplicateKeys::kReject && frame.container->contains(key)) {
      error_ = InvalidAt(FieldPath(CurrentContainerPath(), key),
                         "duplicate key; each key may appear only once in an object");
      return false;
    }
    frame.key = key;
    return true;
  }

  bool parse_error(size_t position, const std::string& last_token,
                   const nlohmann::detail::exception& exception) {
    const LineColumn location = LocateByte(text_, position);
    // 406 is nlohmann's "number overflow": a literal such as 1e999 that is infinite as a double.
    if (exception.id == 406) {
      error_ = InvalidAt(
          CurrentValuePath(),
          absl::StrCat("number ", last_token, " is out of range (not a finite double) at line ",
                       location.line, ", column ", location.column));
    } else {
      error_ = absl::InvalidArgumentError(absl::StrCat("JSON syntax error at line ", location.line,
                                                       ", column ", location.column, ": ",
                                                       ParseErrorDetail(exception.what())));
    }
    return false;
  }

 private:
  struct Frame {
    Json* container;
    bool is_array;
    size_t next_index = 0;  // Arrays: index of the next element.
    std::string key;        // Objects: the key of the value being parsed.
  };

  // Places `value` where the parser is (root, next array element or value of the last key) and
  // returns it. Pointers to open containers stay valid: only the innermost one grows.
  Json* Place(Json&& value) {
    if (open_.empty()) {
      root_ = std::move(value);
      return &root_;
    }
    Frame& frame = open_.back();
    if (frame.is_array) {
      frame.container->push_back(std::move(value));
      ++frame.next_index;
      return &frame.container->back();
    }
    Json& slot = (*frame.container)[frame.key];
    slot = std::move(value);
    return &slot;
  }

  bool AddValue(Json&& value) {
    Place(std::move(value));
    return true;
  }

  bool OpenContainer(Json&& empty, bool is_array) {
    Json* container = Place(std::move(empty));
    open_.push_back(Frame{container, is_array});
    return true;
  }

  bool CloseContainer() {
    open_.pop_back();
    return true;
  }

  std::string CurrentContainerPath() const {
    std::string path;
    for (size_t i = 0; i + 1 < open_.size(); ++i) {
      path = ChildPath(path, open_[i], /*child_is_open_container=*/true);
    }
    return path;
  }

  std::string CurrentValuePath() const {
    if (open_.empty()) return "";
    return ChildPath(CurrentContainerPath(), open_.back(), /*child_is_open_container=*/false);
  }

  // The path of the child being parsed inside `frame`, whose own path is `frame_path`.
  static std::string ChildPath(const std::string& frame_path, const Frame& frame,
                               bool child_is_open_container) {
    if (frame.is_array) {
      // An open nested container was placed already, so next_index has moved past it.
      return ElementPath(frame_path, frame.next_index - (child_is_open_container ? 1 : 0));
    }
    return FieldPath(frame_path, frame.key);
  }

  absl::string_view text_;
  DuplicateKeys duplicates_;
  Json root_;
  std::vector<Frame> open_;
  absl::Status error_;
};

}  // namespace

absl::StatusOr<nlohmann::json> ParseJsonText(absl::string_view text, DuplicateKeys duplicates) {
  PathTrackingDomBuilder builder(text, duplicates);
  const bool ok = nlohmann::json::sax_parse(text, &builder, nlohmann::json::input_format_t::json,
                                            /*strict=*/true, /*ignore_comments=*/false);
  if (!ok) {
    absl::Status error = builder.TakeError();
    if (error.ok()) error = absl::InvalidArgumentError("JSON syntax error");
    return error;
  }
  return builder.TakeResult();
}

absl::StatusOr<std::string> ReadWholeFile(const std::filesystem::path& path,
                                          absl::string_view what) {
  std::error_code error;
  const std::filesystem::file_status status = std::filesystem::status(path, error);
  if (!std::filesystem::exists(status)) {
    std::filesystem::path absolute = std::filesystem::absolute(path, error);
    if (error) absolute = path;
    return absl::NotFoundError(absl::StrCat(what, " not found: ", path.string(), " (resolved to ",
                                            absolute.lexically_normal().string(), ")"));
  }
  if (!std::filesystem::is_regular_file(status)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " is not a regular file: ", path.string()));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in.is_open()) {
    return absl::PermissionDeniedError(absl::StrCat(what, " cannot be opened: ", path.string()));
  }
  std::string contents((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) {
    return absl::DataLossError(absl::StrCat(what, " cannot be read: ", path.string()));
  }
  return contents;
}

}  // namespace tilecast::scene_internal
