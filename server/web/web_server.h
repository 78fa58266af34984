// The coordinator's web dashboard (docs/dashboard.md): a small single-page app and its JSON and
// server-sent-event API on an HTTP port of its own (--web-listen). Everything it shows or does
// goes through the coordinator's RenderService with the logged-in user's own token, on an
// in-process channel, so the page sees and may do exactly what that user's CLI may.
#pragma once

#include <grpcpp/grpcpp.h>

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace tilecast::server::web {

// Who a token belongs to, as the coordinator's authentication says.
struct WebUser {
  std::string name;
  std::string role;  // "user", "viewer", "admin".
  bool read_only = false;
};

struct WebOptions {
  std::string listen = "127.0.0.1:0";  // HOST:PORT; port 0 picks a free port.
  std::shared_ptr<grpc::Channel> channel;
  bool auth_enabled = true;
  std::function<absl::StatusOr<WebUser>(std::string_view token)> authenticate;
  // HTTPS with this certificate and key (then cookies are Secure); both empty: plain HTTP.
  std::filesystem::path tls_cert_file;
  std::filesystem::path tls_key_file;
  std::filesystem::path session_key_file;  // session_cookie.h; created when missing.
  std::filesystem::path scratch_dir;       // Decoding finished images.
  absl::Duration session_max_age = absl::Hours(12);
  int max_event_streams = 64;  // Browsers watching jobs at once; 503 above.
  int max_display_side = 1024;
};

class WebServer {
 public:
  // INVALID_ARGUMENT / UNAVAILABLE naming --web-listen when it cannot listen there.
  static absl::StatusOr<std::unique_ptr<WebServer>> Start(WebOptions options);
  ~WebServer();  // Stop().
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  int port() const;
  // Ends every event stream and stops serving; waits for requests in progress.
  void Stop();

  class Impl;

 private:
  explicit WebServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace tilecast::server::web
