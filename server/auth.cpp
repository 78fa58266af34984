#include "server/auth.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/rpc/digest.h"

namespace tilecast::server {
namespace {

absl::StatusOr<std::string> ReadFile(const std::filesystem::path& path, const char* flag) {
  std::ifstream in(path, std::ios::binary);
  if (!in.is_open()) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " \"", path.string(), "\": cannot read"));
  }
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

absl::Status InFile(const absl::Status& status, const char* flag,
                    const std::filesystem::path& path) {
  return absl::Status(status.code(),
                      absl::StrCat(flag, " \"", path.string(), "\": ", status.message()));
}

// The token of "Bearer <token>" (scheme case-insensitive, RFC 6750), or empty.
absl::string_view BearerToken(absl::string_view header) {
  constexpr absl::string_view kScheme = "bearer ";
  if (header.size() <= kScheme.size() ||
      !absl::EqualsIgnoreCase(header.substr(0, kScheme.size()), kScheme)) {
    return {};
  }
  return absl::StripAsciiWhitespace(header.substr(kScheme.size()));
}

// Every stored hash is compared, so the time taken does not say which one matched.
int FindHash(const std::vector<std::string>& hashes, const std::string& hash) {
  int found = -1;
  for (size_t i = 0; i < hashes.size(); ++i) {
    if (rpc::ConstantTimeEquals(hashes[i], hash)) found = int(i);
  }
  return found;
}

}  // namespace

std::string_view RoleName(Role role) {
  switch (role) {
    case Role::kUser:
      return "user";
    case Role::kViewer:
      return "viewer";
    case Role::kAdmin:
      return "admin";
    case Role::kWorker:
      return "worker";
  }
  return "?";
}

absl::StatusOr<std::vector<UserEntry>> ParseUsers(std::string_view json) {
  nlohmann::json doc = nlohmann::json::parse(json, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return absl::InvalidArgumentError("not valid JSON");
  if (!doc.is_object() || !doc.contains("users") || !doc["users"].is_array()) {
    return absl::InvalidArgumentError("users: required, an array of {name, role, token_sha256}");
  }
  std::vector<UserEntry> users;
  std::set<std::string> names, hashes;
  for (size_t i = 0; i < doc["users"].size(); ++i) {
    const nlohmann::json& u = doc["users"][i];
    const std::string field = absl::StrCat("users[", i, "]");
    if (!u.is_object()) return absl::InvalidArgumentError(absl::StrCat(field, ": not an object"));
    for (const auto& [key, value] : u.items()) {
      if (key != "name" && key != "role" && key != "token_sha256") {
        return absl::InvalidArgumentError(absl::StrCat(field, ".", key, ": unknown field"));
      }
    }
    UserEntry entry;
    if (!u.contains("name") || !u["name"].is_string() || u["name"].get<std::string>().empty()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".name: required, a non-empty string"));
    }
    entry.name = u["name"].get<std::string>();
    const nlohmann::json role_value = u.value("role", nlohmann::json("user"));
    const std::string role = role_value.is_string() ? role_value.get<std::string>() : "";
    if (role != "user" && role != "viewer" && role != "admin") {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".role: must be \"user\", \"viewer\" or \"admin\""));
    }
    entry.role = role == "admin" ? Role::kAdmin : role == "viewer" ? Role::kViewer : Role::kUser;
    if (!u.contains("token_sha256") || !u["token_sha256"].is_string() ||
        !rpc::IsHexDigest(u["token_sha256"].get<std::string>())) {
      return absl::InvalidArgumentError(
          absl::StrCat(field,
                       ".token_sha256: required, the lowercase hex SHA-256 of the token "
                       "(printf %s TOKEN | sha256sum)"));
    }
    entry.token_sha256 = u["token_sha256"].get<std::string>();
    if (!names.insert(entry.name).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".name: \"", entry.name, "\" listed twice"));
    }
    if (!hashes.insert(entry.token_sha256).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".token_sha256: the same token as an earlier user"));
    }
    users.push_back(std::move(entry));
  }
  return users;
}

absl::StatusOr<std::vector<std::string>> ParseTokenHashes(std::string_view text) {
  std::vector<std::string> hashes;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(absl::string_view(text.data(), text.size()), '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line.substr(0, line.find('#')));
    if (line.empty()) continue;
    // `sha256sum` prints "<hash>  -"; take the first word.
    line = line.substr(0, line.find_first_of(" \t"));
    if (!rpc::IsHexDigest(std::string_view(line.data(), line.size()))) {
      return absl::InvalidArgumentError(absl::StrCat(
          "line ", line_number, ": not a lowercase hex SHA-256 (printf %s TOKEN | sha256sum)"));
    }
    hashes.emplace_back(line);
  }
  return hashes;
}

absl::StatusOr<std::unique_ptr<Authenticator>> Authenticator::Create(const AuthOptions& options) {
  std::unique_ptr<Authenticator> auth(new Authenticator());
  if (options.no_auth) return auth;
  if (options.users_file.empty()) {
    return absl::InvalidArgumentError(
        "no authentication: give --users-file FILE (env TILECAST_USERS_FILE), or pass "
        "--no-auth to let anyone who reaches the coordinator use it");
  }
  auth->enabled_ = true;
  absl::StatusOr<std::string> users_text = ReadFile(options.users_file, "--users-file");
  if (!users_text.ok()) return users_text.status();
  absl::StatusOr<std::vector<UserEntry>> users = ParseUsers(*users_text);
  if (!users.ok()) return InFile(users.status(), "--users-file", options.users_file);
  auth->users_ = *std::move(users);
  if (!options.worker_token_file.empty()) {
    absl::StatusOr<std::string> text = ReadFile(options.worker_token_file, "--worker-token-file");
    if (!text.ok()) return text.status();
    absl::StatusOr<std::vector<std::string>> hashes = ParseTokenHashes(*text);
    if (!hashes.ok())
      return InFile(hashes.status(), "--worker-token-file", options.worker_token_file);
    auth->worker_token_hashes_ = *std::move(hashes);
  }
  auth->worker_certificates_ = options.worker_certificates;
  if (auth->worker_token_hashes_.empty() && !auth->worker_certificates_) {
    return absl::InvalidArgumentError(
        "no worker credential: give --worker-token-file FILE (env TILECAST_WORKER_TOKEN_FILE) "
        "or --tls-worker-ca FILE (workers present certificates it signed)");
  }
  for (const std::string& hash : auth->worker_token_hashes_) {
    for (const UserEntry& user : auth->users_) {
      if (user.token_sha256 == hash) {
        return absl::InvalidArgumentError(absl::StrCat(
            "--worker-token-file: a worker token is also user \"", user.name, "\"'s token"));
      }
    }
  }
  return auth;
}

absl::StatusOr<Principal> Authenticator::Authenticate(
    const std::multimap<grpc::string_ref, grpc::string_ref>& metadata,
    bool peer_certificate_verified, Api api) const {
  if (!enabled_) return Principal{"", Role::kAdmin};
  const char* api_name = api == Api::kClient ? "RenderService" : "WorkerService";
  std::optional<Principal> who;
  auto header = metadata.find("authorization");
  if (header != metadata.end()) {
    const absl::string_view token =
        BearerToken(absl::string_view(header->second.data(), header->second.size()));
    if (!token.empty()) {
      const std::string hash = rpc::Sha256Hex(std::string_view(token.data(), token.size()));
      std::vector<std::string> user_hashes;
      user_hashes.reserve(users_.size());
      for (const UserEntry& user : users_) user_hashes.push_back(user.token_sha256);
      const int user = FindHash(user_hashes, hash);
      const int worker = FindHash(worker_token_hashes_, hash);
      if (user >= 0) who = Principal{users_[size_t(user)].name, users_[size_t(user)].role};
      if (worker >= 0) who = Principal{"worker", Role::kWorker};
    }
  }
  if (!who && worker_certificates_ && peer_certificate_verified) {
    who = Principal{"worker", Role::kWorker};
  }
  if (!who) {
    return absl::UnauthenticatedError(absl::StrCat(
        api_name, ": no valid credential; send \"authorization: Bearer <token>\" ",
        api == Api::kClient ? "with a user's token (--token-file or TILECAST_TOKEN)"
                            : "with a join token (--join-token-file or TILECAST_JOIN_TOKEN)"));
  }
  if ((api == Api::kWorker) != (who->role == Role::kWorker)) {
    return absl::PermissionDeniedError(
        api == Api::kWorker
            ? absl::StrCat(api_name, ": user \"", who->name, "\" is not a worker")
            : absl::StrCat(api_name, ": a worker credential cannot call the client API"));
  }
  return *who;
}

absl::StatusOr<Principal> Authenticator::AuthenticateUserToken(std::string_view token) const {
  const std::string header = "Bearer " + std::string(token);
  const std::multimap<grpc::string_ref, grpc::string_ref> metadata = {
      {grpc::string_ref("authorization"), grpc::string_ref(header)}};
  return Authenticate(metadata, /*peer_certificate_verified=*/false, Api::kClient);
}

absl::StatusOr<Principal> Authenticator::Authenticate(const grpc::CallbackServerContext& context,
                                                      Api api) const {
  if (!enabled_) return Principal{"", Role::kAdmin};
  // A certificate is only ever in the auth context after the handshake verified it against
  // --tls-worker-ca (GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY and stricter).
  std::shared_ptr<const grpc::AuthContext> auth_context = context.auth_context();
  const bool verified = auth_context != nullptr && auth_context->IsPeerAuthenticated();
  return Authenticate(context.client_metadata(), verified, api);
}

}  // namespace tilecast::server
