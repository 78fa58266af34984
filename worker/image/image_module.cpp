// Opens libtilecast_oiio.so (image_module.h): next to the binaries as installed
// (<prefix>/bin/../lib/tilecast/), else where this build tree put it.
#include "worker/image/image_module.h"

#include <dlfcn.h>

#include <atomic>
#include <cstdlib>
#include <mutex>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

#ifndef TILECAST_IMAGE_MODULE_BUILD_PATH
#error "define TILECAST_IMAGE_MODULE_BUILD_PATH (worker/image/CMakeLists.txt)"
#endif

namespace tilecast::image_module {
namespace {

constexpr const char* kModuleName = "libtilecast_oiio.so";

// OpenImageIO's dependencies bring a threaded OpenBLAS (through OpenCV and armadillo), which
// starts a thread per core as the module loads, and each spins on sched_yield for ~0.1 s before
// it sleeps: CPU taken from the render threads (5 % of a 2-thread `tilecast render`'s samples,
// bench/results/speed.md) for a library tilecast never calls. With one thread OpenBLAS starts
// none. Set before main(), while the process has one thread (setenv races with getenv on
// others); a value the user set is kept.
[[gnu::constructor]] void KeepOpenBlasToTheCallingThread() {
  setenv("OPENBLAS_NUM_THREADS", "1", /*overwrite=*/0);
}

std::vector<std::filesystem::path> Candidates() {
  std::vector<std::filesystem::path> candidates;
  std::error_code error;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) {
    candidates.push_back(self.parent_path().parent_path() / "lib" / "tilecast" / kModuleName);
  }
  candidates.emplace_back(TILECAST_IMAGE_MODULE_BUILD_PATH);
  return candidates;
}

struct Loading {
  std::once_flag once;
  absl::StatusOr<const Api*> api = absl::InternalError("image module: not loaded");
  std::atomic<bool> loaded{false};
};

Loading& State() {
  static Loading* state = new Loading;  // Never destroyed: used until the process ends.
  return *state;
}

absl::StatusOr<const Api*> Open() {
  std::vector<std::string> tried;
  for (const std::filesystem::path& candidate : Candidates()) {
    std::error_code error;
    if (!std::filesystem::exists(candidate, error)) {
      tried.push_back(absl::StrCat(candidate.string(), ": not found"));
      continue;
    }
    // RTLD_LOCAL: OpenImageIO's own dependencies stay out of the process's global namespace.
    void* handle = dlopen(candidate.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      tried.push_back(absl::StrCat(candidate.string(), ": ", dlerror()));
      continue;
    }
    using Entry = const Api* (*)();
    const auto entry = reinterpret_cast<Entry>(dlsym(handle, "tilecast_image_module_api"));
    const Api* api = entry != nullptr ? entry() : nullptr;
    if (api == nullptr || api->version != Api::kVersion) {
      tried.push_back(absl::StrCat(candidate.string(), ": not this build's module (version ",
                                   api != nullptr ? api->version : -1, ", want ", Api::kVersion,
                                   ")"));
      continue;  // The handle stays open; dlclose of a library OpenImageIO initialised is unsafe.
    }
    return api;
  }
  return absl::InternalError(
      absl::StrCat("image support (OpenImageIO) is unavailable: cannot load ", kModuleName, " (",
                   absl::StrJoin(tried, "; "), "); it is installed in lib/tilecast/ next to bin/"));
}

}  // namespace

absl::StatusOr<const Api*> Load() {
  Loading& state = State();
  std::call_once(state.once, [&] {
    state.api = Open();
    state.loaded = state.api.ok();
  });
  return state.api;
}

bool Loaded() { return State().loaded; }

}  // namespace tilecast::image_module
