// Shared by the security suites: a test CA and certificates made by deploy/make-test-ca.sh in a
// temp dir, users alice and bob (role user), carol (viewer) and root (admin) with their token
// files, a worker
// join token, and the ClusterSecurity that wires them into the integration harness.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "tests/integration/harness.h"

namespace tilecast::testing {

struct SecureFarm {
  std::filesystem::path dir;
  std::filesystem::path ca, server_cert, server_key, worker_cert, worker_key;
  std::filesystem::path users, worker_tokens, join_token;
  std::filesystem::path token_file(const std::string& user) const {
    return dir / (user + ".token");
  }
  std::string token(const std::string& user) const { return user + "-secret-token"; }

  SecureFarm(const SecureFarm&) = delete;
  SecureFarm& operator=(const SecureFarm&) = delete;
  // Kept when a test failed, like the Cluster's folder, for its logs.
  ~SecureFarm() {
    std::error_code error;
    if (!::testing::Test::HasFailure()) std::filesystem::remove_all(dir, error);
  }

  explicit SecureFarm(const std::string& name) : dir(MakeTempDir(name)) {
    const std::string command =
        absl::StrCat("bash '", (SourceDir() / "deploy/make-test-ca.sh").string(), "' '",
                     (dir / "pki").string(), "' 1 > '", (dir / "pki.log").string(), "' 2>&1");
    EXPECT_EQ(std::system(command.c_str()), 0) << "deploy/make-test-ca.sh failed";
    ca = dir / "pki/ca.pem";
    server_cert = dir / "pki/server.pem";
    server_key = dir / "pki/server.key";
    worker_cert = dir / "pki/worker.pem";
    worker_key = dir / "pki/worker.key";
    std::string json = R"({"users": [)";
    for (const auto& [user, role] :
         {std::pair{"alice", "user"}, {"bob", "user"}, {"carol", "viewer"}, {"root", "admin"}}) {
      std::ofstream(token_file(user)) << token(user) << "\n";
      absl::StrAppend(&json, user == std::string("alice") ? "" : ",", R"({"name": ")", user,
                      R"(", "role": ")", role, R"(", "token_sha256": ")",
                      rpc::Sha256Hex(token(user)), R"("})");
    }
    users = dir / "users.json";
    std::ofstream(users) << json << "]}\n";
    join_token = dir / "join.token";
    std::ofstream(join_token) << "worker-join-token\n";
    worker_tokens = dir / "worker-tokens";
    std::ofstream(worker_tokens) << rpc::Sha256Hex("worker-join-token") << "  -\n";
  }

  // TLS on every channel, users' tokens, workers joining with the join token; the test's stub
  // and the CLI act as `user`.
  ClusterSecurity Security(const std::string& user = "root") const {
    ClusterSecurity s;
    s.coordinator_flags = {"--tls-cert",          server_cert.string(),  "--tls-key",
                           server_key.string(),   "--users-file",        users.string(),
                           "--worker-token-file", worker_tokens.string()};
    s.worker_flags = {"--tls-ca", ca.string(), "--join-token-file", join_token.string()};
    s.cli_flags = {"--tls-ca", ca.string(), "--token-file", token_file(user).string()};
    s.stub = Client(user);
    return s;
  }
  rpc::ClientSecurity Client(const std::string& user) const {
    rpc::ClientSecurity c;
    c.ca_file = ca;
    if (!user.empty()) c.token = user == "worker" ? "worker-join-token" : token(user);
    return c;
  }
};

template <typename Service>
std::unique_ptr<typename Service::Stub> StubFor(const std::string& address,
                                                const rpc::ClientSecurity& security) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = rpc::MakeChannel(address, security);
  EXPECT_TRUE(channel.ok()) << channel.status();
  return Service::NewStub(*channel);
}

inline std::chrono::system_clock::time_point Soon() {
  return std::chrono::system_clock::now() + std::chrono::seconds(10);
}

}  // namespace tilecast::testing
