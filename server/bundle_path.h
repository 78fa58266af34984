// Internal to the coordinator: the rule for file paths inside a scene bundle.
#pragma once

#include <filesystem>
#include <string>

namespace tilecast::server {

// A bundle path must stay inside the bundle folder: relative, '/'-separated, no '.' or '..'.
inline bool IsSafeRelativePath(const std::string& p) {
  if (p.empty() || p.front() == '/' || p.find('\\') != std::string::npos) return false;
  for (const auto& part : std::filesystem::path(p)) {
    if (part == ".." || part == ".") return false;
  }
  return true;
}

}  // namespace tilecast::server
