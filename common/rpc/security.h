// How tilecast processes protect their gRPC connections: TLS certificates and bearer tokens as
// plain values (no gRPC in this header, so option structs can carry them). The credentials
// themselves are built in one place, common/rpc/channel.cpp.
#pragma once

#include <filesystem>
#include <string>

#include "absl/status/statusor.h"

namespace tilecast::rpc {

// A client's side of a connection to the coordinator (the CLI and workers).
struct ClientSecurity {
  // Plaintext (no TLS) only when asked for by name: --insecure-plaintext.
  bool insecure_plaintext = false;
  std::filesystem::path ca_file;    // --tls-ca: PEM roots that must have signed the server.
  std::filesystem::path cert_file;  // --tls-cert / --tls-key: a client certificate (workers
  std::filesystem::path key_file;   // under mutual TLS); both or neither.
  std::string token;                // Sent as "authorization: Bearer <token>" on every call.

  static ClientSecurity Plaintext(std::string token = {}) {
    ClientSecurity s;
    s.insecure_plaintext = true;
    s.token = std::move(token);
    return s;
  }
};

// A server's side: the coordinator's listeners.
struct ServerSecurity {
  bool insecure_plaintext = false;  // --insecure-plaintext.
  std::filesystem::path cert_file;  // --tls-cert: PEM certificate chain.
  std::filesystem::path key_file;   // --tls-key: its PEM private key.
  // --tls-worker-ca: PEM roots for client certificates. Empty: none are asked for. Set: a
  // certificate a client presents must chain to it; `require_client_cert` refuses the TLS
  // handshake of clients without one.
  std::filesystem::path client_ca_file;
  bool require_client_cert = false;
};

// A secret read from a file (--token-file, --join-token-file): the contents without
// surrounding whitespace. `flag` names the file's flag in errors.
absl::StatusOr<std::string> ReadSecretFile(const std::filesystem::path& path,
                                           const std::string& flag);

}  // namespace tilecast::rpc
