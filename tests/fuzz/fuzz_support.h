// Shared by the fuzz targets: a scratch folder per process, file writing, and a property check
// that fails the run. Targets keep their state in function-local statics, so libFuzzer and the
// replay main (replay_main.cpp) drive them the same way.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace tilecast::fuzz {

// A fresh folder under the system temp dir, created on first use and removed at exit.
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path* dir = [] {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "tilecast-fuzz-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) {
      std::perror("mkdtemp");
      std::abort();
    }
    auto* created = new std::filesystem::path(pattern);
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(ScratchDir(), ignored);
    });
    return created;
  }();
  return *dir;
}

// Writes `contents` to `path` (parent folders included); aborts when it cannot, since every
// later input would then test nothing.
inline void WriteFile(const std::filesystem::path& path, std::string_view contents) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(contents.data(), std::streamsize(contents.size()));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
}

// A violated property is a finding like a crash: print it and abort, so libFuzzer saves the
// input and the replay test fails.
#define TILECAST_FUZZ_CHECK(condition, ...)                               \
  do {                                                                    \
    if (!(condition)) {                                                   \
      std::fprintf(stderr, "fuzz property violated: %s\n  ", #condition); \
      std::fprintf(stderr, __VA_ARGS__);                                  \
      std::fprintf(stderr, "\n");                                         \
      std::abort();                                                       \
    }                                                                     \
  } while (false)

}  // namespace tilecast::fuzz
