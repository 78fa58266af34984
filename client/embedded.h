// The embedded default: a coordinator and one local worker inside this process, connected by
// gRPC in-process channels. The same services and messages as a render farm, without sockets.
// `tilecast render` and the service benchmark both run through it.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "client/client.h"

namespace tilecast::client {

class EmbeddedService {
 public:
  // `threads`: render threads of the local worker (0: all cores). `data_dir`: the
  // coordinator's uploads and images (empty: a fresh temp dir).
  // `listen`: empty (the default) serves no TCP port, so no other process can reach the
  // coordinator; HOST:PORT also serves it there, plaintext and without authentication.
  // `web_listen`: HOST:PORT serving the web dashboard (docs/dashboard.md), the same way.
  static absl::StatusOr<std::unique_ptr<EmbeddedService>> Start(
      int threads, const std::filesystem::path& data_dir = {}, const std::string& listen = {},
      const std::string& web_listen = {});
  ~EmbeddedService();  // Drains the worker (idle by then), shuts the coordinator down.
  EmbeddedService(const EmbeddedService&) = delete;
  EmbeddedService& operator=(const EmbeddedService&) = delete;

  // How a client reaches the embedded coordinator (through its in-process channel).
  const CallOptions& call() const { return call_; }
  int web_port() const;  // 0 without a dashboard.

 private:
  struct Parts;
  explicit EmbeddedService(std::unique_ptr<Parts> parts);
  std::unique_ptr<Parts> parts_;
  CallOptions call_;
};

}  // namespace tilecast::client
