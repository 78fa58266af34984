// The dashboard's session cookie: the user's token and the login time, sealed with AES-256-GCM
// under a key kept in the coordinator's data folder (web-session.key, 0600). The browser can
// neither read nor forge it (HttpOnly, authenticated encryption), the coordinator keeps no
// session table, and a session survives a coordinator restart on the same --data-dir, so a
// watching browser reconnects without logging in again.
//
// The CSRF token is an HMAC of the cookie under a second key: the page reads it from
// GET /api/session and sends it as X-CSRF-Token on every POST; a page of another origin can
// make the browser send the cookie, but cannot read the token.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace tilecast::server::web {

struct Session {
  std::string token;  // Empty with --no-auth.
  absl::Time issued;
};

class SessionSealer {
 public:
  // Reads the key file, or creates it with fresh random keys (mode 0600) when it is missing.
  // FAILED_PRECONDITION naming the file when it cannot be read or written or has the wrong size.
  static absl::StatusOr<std::unique_ptr<SessionSealer>> FromKeyFile(
      const std::filesystem::path& file);

  std::string Seal(const Session& session) const;
  // Nothing for a cookie this key did not seal (tampered with, another coordinator's, garbage),
  // or one older than `max_age`.
  std::optional<Session> Unseal(std::string_view cookie, absl::Time now,
                                absl::Duration max_age) const;
  std::string CsrfToken(std::string_view cookie) const;
  // Constant-time comparison of a presented CSRF token with the cookie's.
  bool CsrfMatches(std::string_view cookie, std::string_view presented) const;

 private:
  static constexpr size_t kKeyBytes = 32;
  SessionSealer() = default;
  std::array<uint8_t, kKeyBytes> seal_key_{};
  std::array<uint8_t, kKeyBytes> csrf_key_{};
};

}  // namespace tilecast::server::web
