// The dashboard's static files (server/web/static), embedded in the binary at build time by
// cmake/EmbedAssets.cmake, so the coordinator serves them with nothing to install or download.
#pragma once

#include <span>
#include <string_view>

namespace tilecast::server::web {

struct Asset {
  const char* path;          // "/app.js"
  const char* content_type;  // "text/javascript; charset=utf-8"
  std::string_view bytes;
};

std::span<const Asset> Assets();

}  // namespace tilecast::server::web
