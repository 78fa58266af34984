// --port-file and friends: how a started server tells a script or test which port it bound.
#pragma once

#include <string>

namespace tilecast::rpc {

// Writes `port` and a newline to `file` (nothing when `file` is empty), beside its final name
// first and then renamed, so a reader never sees a partial file.
void WritePortFile(const std::string& file, int port);

}  // namespace tilecast::rpc
