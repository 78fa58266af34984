// server/auth: the users file and the decision Authenticate makes for each credential and API.
#include <gtest/gtest.h>

#include <fstream>
#include <system_error>
#include <vector>

#include "common/rpc/digest.h"
#include "server/auth.h"

namespace tilecast::server {
namespace {

using Metadata = std::multimap<grpc::string_ref, grpc::string_ref>;

const std::string kAliceHash = rpc::Sha256Hex("alice-token");
const std::string kRootHash = rpc::Sha256Hex("root-token");
const std::string kJoinHash = rpc::Sha256Hex("join-token");

std::vector<std::filesystem::path>& WrittenFiles() {
  static std::vector<std::filesystem::path> files;
  return files;
}

// Every file a test wrote is removed when the test process ends.
class RemoveWrittenFiles : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code error;
    for (const auto& path : WrittenFiles()) std::filesystem::remove(path, error);
  }
};
::testing::Environment* const kRemoveWrittenFiles =
    ::testing::AddGlobalTestEnvironment(new RemoveWrittenFiles);

std::filesystem::path WriteFile(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("tilecast-auth-" + std::to_string(getpid()) + "-" + name);
  std::ofstream(path) << text;
  WrittenFiles().push_back(path);
  return path;
}

std::unique_ptr<Authenticator> MakeAuthenticator(bool certificates = false) {
  AuthOptions options;
  options.users_file = WriteFile("users.json", R"({"users": [
      {"name": "alice", "role": "user", "token_sha256": ")" +
                                                   kAliceHash + R"("},
      {"name": "root", "role": "admin", "token_sha256": ")" +
                                                   kRootHash + R"("}]})");
  options.worker_token_file = WriteFile("workers", "# join tokens\n" + kJoinHash + "  -\n");
  options.worker_certificates = certificates;
  auto auth = Authenticator::Create(options);
  EXPECT_TRUE(auth.ok()) << auth.status();
  return auth.ok() ? *std::move(auth) : nullptr;
}

absl::StatusOr<Principal> Call(const Authenticator& auth, const std::string& header, Api api,
                               bool certificate = false) {
  Metadata metadata;
  if (!header.empty()) metadata.emplace("authorization", header);
  return auth.Authenticate(metadata, certificate, api);
}

TEST(AuthModule, TokensMapToTheirUsersAndRoles) {
  auto auth = MakeAuthenticator();
  ASSERT_NE(auth, nullptr);
  absl::StatusOr<Principal> alice = Call(*auth, "Bearer alice-token", Api::kClient);
  ASSERT_TRUE(alice.ok()) << alice.status();
  EXPECT_EQ(alice->name, "alice");
  EXPECT_FALSE(alice->admin());
  absl::StatusOr<Principal> root = Call(*auth, "bearer root-token", Api::kClient);
  ASSERT_TRUE(root.ok()) << root.status();
  EXPECT_TRUE(root->admin());
  absl::StatusOr<Principal> worker = Call(*auth, "Bearer join-token", Api::kWorker);
  ASSERT_TRUE(worker.ok()) << worker.status();
  EXPECT_EQ(worker->role, Role::kWorker);
}

TEST(AuthModule, MissingOrUnknownCredentialIsUnauthenticated) {
  auto auth = MakeAuthenticator();
  ASSERT_NE(auth, nullptr);
  for (const std::string& header : std::vector<std::string>{
           "", "Bearer wrong", "Basic YWxpY2U6eA==", "Bearer ", "alice-token", kAliceHash}) {
    for (Api api : {Api::kClient, Api::kWorker}) {
      absl::StatusOr<Principal> who = Call(*auth, header, api);
      EXPECT_EQ(who.status().code(), absl::StatusCode::kUnauthenticated) << header;
      EXPECT_NE(who.status().message().find("no valid credential"), std::string::npos);
    }
  }
  EXPECT_NE(Call(*auth, "", Api::kClient).status().message().find("--token-file or TILECAST_TOKEN"),
            std::string::npos);
  // A stored hash is not a password: sending it does not authenticate.
  EXPECT_FALSE(Call(*auth, "Bearer " + kAliceHash, Api::kClient).ok());
}

TEST(AuthModule, CredentialOfTheOtherApiIsPermissionDenied) {
  auto auth = MakeAuthenticator();
  ASSERT_NE(auth, nullptr);
  absl::Status user_as_worker = Call(*auth, "Bearer root-token", Api::kWorker).status();
  EXPECT_EQ(user_as_worker.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(user_as_worker.message(), "WorkerService: user \"root\" is not a worker");
  absl::Status worker_as_user = Call(*auth, "Bearer join-token", Api::kClient).status();
  EXPECT_EQ(worker_as_user.code(), absl::StatusCode::kPermissionDenied);
}

TEST(AuthModule, VerifiedCertificateIsAWorkerOnlyWhenEnabled) {
  auto without = MakeAuthenticator(false);
  auto with = MakeAuthenticator(true);
  ASSERT_NE(without, nullptr);
  ASSERT_NE(with, nullptr);
  EXPECT_EQ(Call(*without, "", Api::kWorker, true).status().code(),
            absl::StatusCode::kUnauthenticated);
  absl::StatusOr<Principal> worker = Call(*with, "", Api::kWorker, true);
  ASSERT_TRUE(worker.ok()) << worker.status();
  EXPECT_EQ(worker->role, Role::kWorker);
  EXPECT_EQ(Call(*with, "", Api::kClient, true).status().code(),
            absl::StatusCode::kPermissionDenied);
  // A user token on a connection with a worker certificate is still that user.
  EXPECT_EQ(Call(*with, "Bearer alice-token", Api::kClient, true)->name, "alice");
}

TEST(AuthModule, NoAuthIsOneAnonymousAdmin) {
  auto auth = Authenticator::Create({.no_auth = true});
  ASSERT_TRUE(auth.ok());
  EXPECT_FALSE((*auth)->enabled());
  absl::StatusOr<Principal> anyone = Call(**auth, "", Api::kWorker);
  ASSERT_TRUE(anyone.ok());
  EXPECT_TRUE(anyone->admin());
}

TEST(AuthModule, StartRefusesWithoutUsersOrWorkerCredential) {
  absl::Status none = Authenticator::Create({}).status();
  EXPECT_EQ(none.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(none.message().find("--users-file"), std::string::npos) << none;
  EXPECT_NE(none.message().find("--no-auth"), std::string::npos) << none;
  AuthOptions users_only;
  users_only.users_file = WriteFile("users-only.json", R"({"users": []})");
  absl::Status no_workers = Authenticator::Create(users_only).status();
  EXPECT_NE(no_workers.message().find("--worker-token-file"), std::string::npos) << no_workers;
  EXPECT_NE(no_workers.message().find("--tls-worker-ca"), std::string::npos) << no_workers;
}

TEST(AuthModule, UsersFileErrorsNameTheField) {
  auto error = [](const std::string& json) {
    return std::string(ParseUsers(json).status().message());
  };
  EXPECT_EQ(error("[]"), "users: required, an array of {name, role, token_sha256}");
  EXPECT_EQ(error("{"), "not valid JSON");
  EXPECT_EQ(error(R"({"users": [{"role": "user", "token_sha256": ")" + kAliceHash + "\"}]}"),
            "users[0].name: required, a non-empty string");
  EXPECT_EQ(
      error(R"({"users": [{"name": "a", "role": "root", "token_sha256": ")" + kAliceHash + "\"}]}"),
      "users[0].role: must be \"user\", \"viewer\" or \"admin\"");
  EXPECT_EQ(error(R"({"users": [{"name": "a", "token_sha256": "secret"}]})"),
            "users[0].token_sha256: required, the lowercase hex SHA-256 of the token "
            "(printf %s TOKEN | sha256sum)");
  EXPECT_EQ(
      error(R"({"users": [{"name": "a", "token": "x", "token_sha256": ")" + kAliceHash + "\"}]}"),
      "users[0].token: unknown field");
  EXPECT_EQ(error(R"({"users": [{"name": "a", "token_sha256": ")" + kAliceHash +
                  R"("}, {"name": "a", "token_sha256": ")" + kRootHash + "\"}]}"),
            "users[1].name: \"a\" listed twice");
  EXPECT_EQ(std::string(ParseTokenHashes("# ok\n\nnot-a-hash\n").status().message()),
            "line 3: not a lowercase hex SHA-256 (printf %s TOKEN | sha256sum)");
}

}  // namespace
}  // namespace tilecast::server
