// One log format for every tilecast process.
#pragma once

#include <string>

namespace tilecast::rpc {

// Where a process's log records go. The services log to stdout, where container runtimes and
// process supervisors collect them; the CLI to stderr, because its stdout carries results
// (job ids, tables) that scripts read.
enum class LogStream { kStdout, kStderr };

// Sets the default spdlog logger to one-line key=value records on `stream`:
//   ts=2024-05-01T12:00:00.123 level=info comp=coordinator msg="job submitted"
//   job=job-5f0c9e2a8b7d4136a1e09c3b7d52f8e4
void SetupLogging(const std::string& component, const std::string& level,
                  LogStream stream = LogStream::kStderr);

}  // namespace tilecast::rpc
