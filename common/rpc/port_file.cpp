#include "common/rpc/port_file.h"

#include <cstdio>
#include <fstream>

namespace tilecast::rpc {

void WritePortFile(const std::string& file, int port) {
  if (file.empty()) return;
  const std::string tmp = file + ".tmp";
  std::ofstream(tmp) << port << "\n";
  std::rename(tmp.c_str(), file.c_str());
}

}  // namespace tilecast::rpc
