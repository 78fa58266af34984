#include "common/rpc/logging.h"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <memory>

namespace tilecast::rpc {

void SetupLogging(const std::string& component, const std::string& level, LogStream stream) {
  spdlog::sink_ptr sink;
  if (stream == LogStream::kStdout) {
    sink = std::make_shared<spdlog::sinks::stdout_sink_mt>();
  } else {
    sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();
  }
  auto logger = std::make_shared<spdlog::logger>(component, std::move(sink));
  logger->set_pattern("ts=%Y-%m-%dT%H:%M:%S.%e level=%l comp=%n %v");
  logger->set_level(spdlog::level::from_str(level));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

}  // namespace tilecast::rpc
