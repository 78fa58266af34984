// gRPC channel and server settings shared by the coordinator, the worker and the CLI: message
// sizes, keepalive, reconnect back-off and deadlines, set once here for every server and channel.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/time/time.h"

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
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address,
                                           const KeepaliveOptions& keepalive = {});
// Deadline helper: now + timeout.
std::chrono::system_clock::time_point DeadlineAfter(absl::Duration timeout);

}  // namespace tilecast::rpc
