// Fuzzes the bundle path rule every layer applies (common/types/bundle_path.h, CheckBundlePath).
// The property is the one the rule exists for: a path it accepts, joined to a bundle folder and
// normalised lexically, stays inside that folder.
#include <cstdint>
#include <filesystem>
#include <string>

#include "common/types/bundle_path.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path(reinterpret_cast<const char*>(data), size);
  const absl::Status checked = tilecast::CheckBundlePath(path);
  if (!checked.ok()) {
    TILECAST_FUZZ_CHECK(!checked.message().empty(), "refusal of \"%s\" without a message",
                        path.c_str());
    return 0;
  }
  const std::filesystem::path relative = std::filesystem::path(path).lexically_normal();
  TILECAST_FUZZ_CHECK(relative.is_relative(), "accepted \"%s\" is absolute", path.c_str());
  TILECAST_FUZZ_CHECK(relative.empty() || *relative.begin() != "..",
                      "accepted \"%s\" normalises to \"%s\", outside the bundle", path.c_str(),
                      relative.c_str());
  const std::filesystem::path bundle("/bundle");
  const std::filesystem::path joined = (bundle / path).lexically_normal();
  const std::filesystem::path inside = joined.lexically_relative(bundle);
  TILECAST_FUZZ_CHECK(!inside.empty() && *inside.begin() != "..",
                      "accepted \"%s\" resolves to \"%s\", outside /bundle", path.c_str(),
                      joined.c_str());
  return 0;
}
