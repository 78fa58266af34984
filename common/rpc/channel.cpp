#include "common/rpc/channel.h"

#include <grpcpp/support/client_interceptor.h>

#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"

namespace tilecast::rpc {
namespace {

absl::StatusOr<std::string> ReadPem(const std::filesystem::path& path, const std::string& flag) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  if (!in.is_open() || in.bad()) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " \"", path.string(), "\": cannot read"));
  }
  if (text.str().find("-----BEGIN ") == std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, " \"", path.string(), "\": not a PEM file"));
  }
  return text.str();
}

// Adds "authorization: Bearer <token>" to every call of a channel. An interceptor rather than
// call credentials, because gRPC sends call credentials over TLS only and --insecure-plaintext
// test clusters authenticate too.
class BearerTokenInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit BearerTokenInterceptor(const std::string& header) : header_(header) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_INITIAL_METADATA)) {
      methods->GetSendInitialMetadata()->emplace("authorization", header_);
    }
    methods->Proceed();
  }

 private:
  const std::string& header_;  // Owned by the factory, which the channel keeps.
};

class BearerTokenInterceptorFactory final
    : public grpc::experimental::ClientInterceptorFactoryInterface {
 public:
  explicit BearerTokenInterceptorFactory(const std::string& token)
      : header_(absl::StrCat("Bearer ", token)) {}
  grpc::experimental::Interceptor* CreateClientInterceptor(
      grpc::experimental::ClientRpcInfo* /*info*/) override {
    return new BearerTokenInterceptor(header_);
  }

 private:
  const std::string header_;
};

}  // namespace

absl::StatusOr<std::string> ReadSecretFile(const std::filesystem::path& path,
                                           const std::string& flag) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  if (!in.is_open() || in.bad()) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " \"", path.string(), "\": cannot read"));
  }
  std::string secret(absl::StripAsciiWhitespace(text.str()));
  if (secret.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " \"", path.string(), "\": empty"));
  }
  return secret;
}

void ConfigureServer(grpc::ServerBuilder& builder, const KeepaliveOptions& keepalive) {
  builder.SetMaxReceiveMessageSize(kMaxMessageBytes);
  builder.SetMaxSendMessageSize(kMaxMessageBytes);
  // Keepalive: ping idle connections so a vanished worker or client is noticed, and accept the
  // clients' pings (same values on both sides, see MakeChannel).
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS,
                             int(absl::ToInt64Milliseconds(keepalive.time)));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                             int(absl::ToInt64Milliseconds(keepalive.timeout)));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                             int(absl::ToInt64Milliseconds(keepalive.time) / 2));
}

grpc::ChannelArguments ChannelArgumentsFor(const KeepaliveOptions& keepalive) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(kMaxMessageBytes);
  args.SetMaxSendMessageSize(kMaxMessageBytes);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, int(absl::ToInt64Milliseconds(keepalive.time)));
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, int(absl::ToInt64Milliseconds(keepalive.timeout)));
  args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  args.SetInt(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  // Reconnect quickly after a coordinator restart (the default backoff grows to 2 minutes).
  // GRPC_ARG_MIN_RECONNECT_BACKOFF_MS is left at its default on purpose: gRPC uses it as the
  // deadline of one connection attempt (TCP + handshake + HTTP/2 SETTINGS), so a small value makes
  // a slow or loaded peer, or a TLS handshake, unreachable ("timed out before receiving SETTINGS
  // frame", grpc/grpc#33423); a refused connection still fails at once and backs off as below.
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
  // A refused connection makes the channel re-resolve the address, and gRPC waits at least this
  // long between resolutions (default 30 s): with the default, a channel whose coordinator was
  // killed and restarted at once kept failing calls with "Connection refused" for ~10 s after
  // the new one listened (workers and clients alike; measured on gRPC 1.51, 127.0.0.1); with
  // 200 ms it was back within ~1 s of the back-off.
  args.SetInt(GRPC_ARG_DNS_MIN_TIME_BETWEEN_RESOLUTIONS_MS, 200);
  return args;
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const std::string& address,
                                                           const ClientSecurity& security,
                                                           const KeepaliveOptions& keepalive,
                                                           bool private_connection) {
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (!security.ca_file.empty()) {
    grpc::SslCredentialsOptions tls;
    absl::StatusOr<std::string> ca = ReadPem(security.ca_file, "--tls-ca");
    if (!ca.ok()) return ca.status();
    tls.pem_root_certs = *ca;
    if (security.cert_file.empty() != security.key_file.empty()) {
      return absl::InvalidArgumentError("--tls-cert and --tls-key: give both or neither");
    }
    if (!security.cert_file.empty()) {
      absl::StatusOr<std::string> cert = ReadPem(security.cert_file, "--tls-cert");
      if (!cert.ok()) return cert.status();
      absl::StatusOr<std::string> key = ReadPem(security.key_file, "--tls-key");
      if (!key.ok()) return key.status();
      tls.pem_cert_chain = *cert;
      tls.pem_private_key = *key;
    }
    credentials = grpc::SslCredentials(tls);
  } else if (security.insecure_plaintext) {
    credentials = grpc::InsecureChannelCredentials();
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "coordinator ", address,
        ": no TLS: give --tls-ca FILE (env TILECAST_TLS_CA), the CA that signed the "
        "coordinator's certificate, or pass --insecure-plaintext to send everything in the clear"));
  }
  std::vector<std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>> interceptors;
  if (!security.token.empty()) {
    interceptors.push_back(std::make_unique<BearerTokenInterceptorFactory>(security.token));
  }
  grpc::ChannelArguments args = ChannelArgumentsFor(keepalive);
  if (private_connection) args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::experimental::CreateCustomChannelWithInterceptors(address, credentials, args,
                                                                 std::move(interceptors));
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerSecurity& security) {
  if (security.cert_file.empty() && security.key_file.empty()) {
    if (security.insecure_plaintext) return grpc::InsecureServerCredentials();
    return absl::InvalidArgumentError(
        "no TLS: give --tls-cert FILE and --tls-key FILE (env TILECAST_TLS_CERT, "
        "TILECAST_TLS_KEY), or pass --insecure-plaintext to serve in the clear");
  }
  if (security.cert_file.empty() || security.key_file.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key: give both");
  }
  absl::StatusOr<std::string> cert = ReadPem(security.cert_file, "--tls-cert");
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadPem(security.key_file, "--tls-key");
  if (!key.ok()) return key.status();
  grpc_ssl_client_certificate_request_type client_certs = GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE;
  std::string client_ca;
  if (!security.client_ca_file.empty()) {
    absl::StatusOr<std::string> ca = ReadPem(security.client_ca_file, "--tls-worker-ca");
    if (!ca.ok()) return ca.status();
    client_ca = *ca;
    // Without `require`, a client may connect without a certificate, but one it presents must
    // verify: a connection that carries a certificate has a verified one.
    client_certs = security.require_client_cert
                       ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                       : GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  grpc::SslServerCredentialsOptions tls(client_certs);
  tls.pem_root_certs = client_ca;
  tls.pem_key_cert_pairs.push_back({*key, *cert});
  return grpc::SslServerCredentials(tls);
}

std::chrono::system_clock::time_point DeadlineAfter(absl::Duration timeout) {
  return std::chrono::system_clock::now() + absl::ToChronoMilliseconds(timeout);
}

}  // namespace tilecast::rpc
