#include "worker/scene/confined_path.h"

#include <algorithm>
#include <deque>
#include <iterator>
#include <system_error>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/types/bundle_path.h"

namespace tilecast::scene_internal {
namespace {

namespace fs = std::filesystem;

// Linux's own limit on symlinks followed while resolving one path (ELOOP).
constexpr int kMaxSymlinks = 40;

absl::Status OutsideRoot(absl::string_view written) {
  // One message for every refusal, whatever is on disk: it must not tell which files exist.
  return absl::InvalidArgumentError(absl::StrCat(
      "\"", absl::CEscape(written), "\" must be a relative path inside the scene's folder"));
}

}  // namespace

fs::path CanonicalRoot(const fs::path& dir) {
  std::error_code error;
  // "" (a scene file named without a folder) is the current folder.
  const fs::path folder = dir.empty() ? fs::path(".") : dir;
  fs::path absolute = fs::absolute(folder, error);
  if (error) absolute = folder;
  fs::path canonical = fs::weakly_canonical(absolute, error);
  return error ? absolute.lexically_normal() : canonical;
}

bool IsWithin(const fs::path& path, const fs::path& root) {
  const auto [root_end, path_end] =
      std::mismatch(root.begin(), root.end(), path.begin(), path.end());
  (void)path_end;
  // A trailing "" part of the root ("/a/b/") matches anything.
  return root_end == root.end() || (std::next(root_end) == root.end() && root_end->empty());
}

absl::StatusOr<ConfinedPath> ResolveInsideRoot(const fs::path& root, const fs::path& from,
                                               absl::string_view written) {
  if (written.empty() || written.front() == '/' || written.find('\0') != written.npos ||
      written.find('\\') != written.npos) {
    return OutsideRoot(written);
  }
  const fs::path lexical = (from / fs::path(std::string(written))).lexically_normal();
  // The normal form must be a valid bundle path: nothing leading out with "..", no "." (the
  // root itself is a folder, not a file).
  if (!CheckBundlePath(lexical.generic_string()).ok()) return OutsideRoot(written);

  std::deque<fs::path> pending(lexical.begin(), lexical.end());
  fs::path current = root;
  int links = 0;
  std::error_code error;
  while (!pending.empty()) {
    const fs::path part = pending.front();
    pending.pop_front();
    if (part.empty() || part == ".") continue;
    if (part == "..") {
      // `current` has no symlinks in it, so its parent is what the kernel would use.
      if (current == root) return OutsideRoot(written);
      current = current.parent_path();
      continue;
    }
    const fs::path next = current / part;  // Inside the root: `current` is, `part` is a name.
    if (!fs::is_symlink(fs::symlink_status(next, error))) {
      current = next;
      continue;
    }
    if (++links > kMaxSymlinks) return OutsideRoot(written);
    const fs::path target = fs::read_symlink(next, error);
    if (error) return OutsideRoot(written);
    std::vector<fs::path> parts;
    if (target.is_absolute()) {
      const fs::path normal = target.lexically_normal();
      if (!IsWithin(normal, root)) return OutsideRoot(written);
      current = root;
      parts.assign(normal.begin(), normal.end());
      parts.erase(parts.begin(), parts.begin() + std::distance(root.begin(), root.end()));
    } else {
      parts.assign(target.begin(), target.end());
    }
    pending.insert(pending.begin(), parts.begin(), parts.end());
  }
  if (!IsWithin(current, root) || current == root) return OutsideRoot(written);
  return ConfinedPath{lexical, current};
}

}  // namespace tilecast::scene_internal
