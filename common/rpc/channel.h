// gRPC channel and server settings shared by the coordinator, the worker and the CLI: message
// sizes, keepalive, reconnect back-off, deadlines, TLS and bearer tokens, set once here for every
// server and channel.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/rpc/security.h"

namespace tilecast::rpc {

inline constexpr int kMaxMessageBytes = 96 << 20;  // Whole-image tiles up to 4 Mpixel fit.
inline constexpr int64_t kChunkBytes = 1 << 20;    // Upload/download chunk size.

struct KeepaliveOptions {
  absl::Duration time = absl::Seconds(20);     // Ping after this much idle time.
  absl::Duration timeout = absl::Seconds(10);  // Drop the connection if the ping is not acked.
};
void ConfigureServer(grpc::ServerBuilder& builder, const KeepaliveOptions& keepalive);
// Message sizes, keepalive and reconnect backoff of every client channel.
grpc::ChannelArguments ChannelArgumentsFor(const KeepaliveOptions& keepalive);
// A channel to `address`: TLS verified against security.ca_file (with a client certificate when
// given), or plaintext with security.insecure_plaintext; security.token rides on every call.
// INVALID_ARGUMENT naming the flags when neither TLS nor plaintext was chosen or a file is bad.
// `private_connection`: the channel shares no connection (subchannel) with other channels to
// the address. A client retrying a coordinator that restarted makes such a channel per attempt,
// because a channel whose connection was refused keeps failing calls at once until its own
// reconnect back-off lets it try again (seconds after the coordinator is back).
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const std::string& address,
                                                           const ClientSecurity& security,
                                                           const KeepaliveOptions& keepalive = {},
                                                           bool private_connection = false);
// Listener credentials: TLS from security's files, or plaintext only when asked for.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerSecurity& security);
// Deadline helper: now + timeout.
std::chrono::system_clock::time_point DeadlineAfter(absl::Duration timeout);

}  // namespace tilecast::rpc
