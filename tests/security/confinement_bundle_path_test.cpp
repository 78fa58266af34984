// The one bundle path rule (common/types/bundle_path.h): what passes stays inside the folder it
// is joined to; everything else is refused with a message that quotes the path and says why.
#include <gtest/gtest.h>

#include <string>

#include "common/types/bundle_path.h"

namespace tilecast {
namespace {

TEST(ConfinementBundlePath, NormalRelativePathsPass) {
  for (const std::string path : {"scene.json", "meshes/cow.obj", "a/b/c/d.bin", "..hidden",
                                 "a..b/c", ".config/x", "name with spaces.obj"}) {
    EXPECT_TRUE(CheckBundlePath(path).ok()) << path << ": " << CheckBundlePath(path);
  }
  EXPECT_TRUE(CheckBundlePath(std::string(kMaxBundlePathBytes, 'a')).ok());
}

TEST(ConfinementBundlePath, EscapesAndNonNormalFormsAreRefusedWithTheReason) {
  const struct {
    std::string path;
    std::string message;
  } cases[] = {
      {"/etc/passwd", "\"/etc/passwd\" must be a relative path inside the bundle (not absolute)"},
      {"../x", "\"../x\" must be a relative path inside the bundle (no '..' parts)"},
      {"a/../../x", "\"a/../../x\" must be a relative path inside the bundle (no '..' parts)"},
      {"a/..", "\"a/..\" must be a relative path inside the bundle (no '..' parts)"},
      {"..", "\"..\" must be a relative path inside the bundle (no '..' parts)"},
      {"./a", "\"./a\" must be a relative path inside the bundle (no '.' parts)"},
      {"a/./b", "\"a/./b\" must be a relative path inside the bundle (no '.' parts)"},
      {"a//b",
       "\"a//b\" must be a relative path inside the bundle (no empty parts: no '//' and no "
       "trailing '/')"},
      {"a/",
       "\"a/\" must be a relative path inside the bundle (no empty parts: no '//' and no "
       "trailing '/')"},
      {"a\\..\\b",
       "\"a\\\\..\\\\b\" must be a relative path inside the bundle ('/'-separated, no '\\')"},
      {std::string("a\0/../../b", 10),
       "\"a\\000/../../b\" must be a relative path inside the bundle (no NUL bytes)"},
      {"", "must not be empty"},
      {std::string(kMaxBundlePathBytes + 1, 'a'),
       "1025 bytes is longer than the limit of 1024 bytes"},
  };
  for (const auto& c : cases) {
    const absl::Status status = CheckBundlePath(c.path);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << c.path;
    EXPECT_EQ(status.message(), c.message);
  }
}

}  // namespace
}  // namespace tilecast
