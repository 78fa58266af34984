// The one rule for file paths inside a scene bundle, checked by every layer that handles them:
// the CLI before upload, the coordinator at SubmitJob, the worker before it writes or reads its
// cache. A path that passes cannot leave the folder it is joined to, lexically (symlinks on disk
// are the scene loader's concern: worker/scene/confined_path.h).
#pragma once

#include <cstddef>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace tilecast {

// Long enough for any real layout, short enough that a path never dominates a message or a
// request.
inline constexpr size_t kMaxBundlePathBytes = 1024;

// OK when `path` is relative, '/'-separated and already normal: not empty, at most
// kMaxBundlePathBytes, no leading '/', no empty, "." or ".." parts, no NUL or '\'. Otherwise
// INVALID_ARGUMENT with a message that starts with the quoted path and says what is wrong, for
// the caller to prefix with the field: `bundle.files[0].path: "../x" must be ...`.
absl::Status CheckBundlePath(absl::string_view path);

}  // namespace tilecast
