#include "common/types/bundle_path.h"

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"

namespace tilecast {
namespace {

absl::Status Refuse(absl::string_view path, absl::string_view why) {
  // CEscape: a NUL or control byte in the path must not cut or garble the message.
  return absl::InvalidArgumentError(absl::StrCat(
      "\"", absl::CEscape(path), "\" must be a relative path inside the bundle (", why, ")"));
}

}  // namespace

absl::Status CheckBundlePath(absl::string_view path) {
  if (path.empty()) return absl::InvalidArgumentError("must not be empty");
  if (path.size() > kMaxBundlePathBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        path.size(), " bytes is longer than the limit of ", kMaxBundlePathBytes, " bytes"));
  }
  if (path.find('\0') != absl::string_view::npos) return Refuse(path, "no NUL bytes");
  if (path.find('\\') != absl::string_view::npos) return Refuse(path, "'/'-separated, no '\\'");
  if (path.front() == '/') return Refuse(path, "not absolute");
  size_t start = 0;
  while (true) {
    const size_t end = path.find('/', start);
    const absl::string_view part =
        path.substr(start, end == absl::string_view::npos ? absl::string_view::npos : end - start);
    if (part.empty()) return Refuse(path, "no empty parts: no '//' and no trailing '/'");
    if (part == ".") return Refuse(path, "no '.' parts");
    if (part == "..") return Refuse(path, "no '..' parts");
    if (end == absl::string_view::npos) return absl::OkStatus();
    start = end + 1;
  }
}

}  // namespace tilecast
