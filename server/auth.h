// Who is calling: the coordinator's one authentication module. Every RPC handler starts with
// Authenticate; what a principal may then see (its own jobs, its own blobs) is decided by the
// handlers' callees (docs/security.md).
//
//   users file (--users-file):  {"users": [{"name": "alice", "role": "user",
//                                           "token_sha256": "<sha256sum of the token>"}]}
//   worker tokens (--worker-token-file): one SHA-256 hex per line, '#' starts a comment.
//
// Tokens arrive as "authorization: Bearer <token>" and are compared by their SHA-256 in
// constant time, so the files hold no secret.
#pragma once

#include <grpcpp/grpcpp.h>

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace tilecast::server {

enum class Api { kClient, kWorker };  // RenderService, WorkerService.
// kUser: submits jobs and sees and changes its own. kViewer: sees every job and worker and
// changes nothing (a farm's monitor screen). kAdmin: sees and changes everything.
enum class Role { kUser, kViewer, kAdmin, kWorker };

struct Principal {
  std::string name;  // The user's name; "worker" for workers; "" with --no-auth.
  Role role = Role::kUser;
  bool admin() const { return role == Role::kAdmin; }
  bool sees_every_job() const { return role == Role::kAdmin || role == Role::kViewer; }
  bool read_only() const { return role == Role::kViewer; }
};

std::string_view RoleName(Role role);  // "user", "viewer", "admin", "worker".

struct UserEntry {
  std::string name;
  Role role = Role::kUser;
  std::string token_sha256;  // Lowercase hex.
};

// The users file's JSON; errors name the field ("users[2].role: ...").
absl::StatusOr<std::vector<UserEntry>> ParseUsers(std::string_view json);
// The worker token file: one hash per line; errors name the line.
absl::StatusOr<std::vector<std::string>> ParseTokenHashes(std::string_view text);

struct AuthOptions {
  bool no_auth = false;                     // --no-auth: everyone is one anonymous admin.
  std::filesystem::path users_file;         // --users-file.
  std::filesystem::path worker_token_file;  // --worker-token-file.
  bool worker_certificates = false;         // A verified client certificate is a worker.
};

class Authenticator {
 public:
  // Reads and checks the files. Without --no-auth a users file is required, and workers need
  // a token file or certificates.
  static absl::StatusOr<std::unique_ptr<Authenticator>> Create(const AuthOptions& options);

  bool enabled() const { return enabled_; }
  // UNAUTHENTICATED without a known credential; PERMISSION_DENIED for a credential of the
  // other API (a user token on WorkerService, a worker credential on RenderService).
  // `peer_certificate_verified`: the TLS handshake verified a client certificate.
  absl::StatusOr<Principal> Authenticate(
      const std::multimap<grpc::string_ref, grpc::string_ref>& metadata,
      bool peer_certificate_verified, Api api) const;
  absl::StatusOr<Principal> Authenticate(const grpc::CallbackServerContext& context, Api api) const;
  // A user's token as the web dashboard's login receives it (same rules as RenderService).
  absl::StatusOr<Principal> AuthenticateUserToken(std::string_view token) const;

 private:
  Authenticator() = default;
  bool enabled_ = false;
  bool worker_certificates_ = false;
  std::vector<UserEntry> users_;
  std::vector<std::string> worker_token_hashes_;
};

}  // namespace tilecast::server
