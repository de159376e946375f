#include "common/log.h"

#include <memory>
#include <mutex>

#include <spdlog/sinks/stdout_sinks.h>

namespace gtgen::logging {
namespace {

std::shared_ptr<spdlog::logger> Make(const std::string& program) {
  auto logger = std::make_shared<spdlog::logger>(
      program, std::make_shared<spdlog::sinks::stderr_sink_mt>());
  logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %-5l %n: %v");
  logger->set_level(spdlog::level::info);
  logger->flush_on(spdlog::level::trace);  // every line at once (logs are read while running)
  return logger;
}

std::mutex mu;
std::shared_ptr<spdlog::logger>& Current() {
  static std::shared_ptr<spdlog::logger> logger = Make("gtgen");
  return logger;
}

}  // namespace

absl::Status Init(const std::string& program, const std::string& level) {
  const spdlog::level::level_enum l = spdlog::level::from_str(level);
  if (l == spdlog::level::off && level != "off") {
    return absl::InvalidArgumentError("--log-level '" + level +
                                      "': give trace, debug, info, warn, error or off");
  }
  auto logger = Make(program);
  logger->set_level(l);
  std::lock_guard<std::mutex> lock(mu);
  Current() = logger;
  return absl::OkStatus();
}

spdlog::logger& Logger() {
  std::lock_guard<std::mutex> lock(mu);
  return *Current();
}

Line::~Line() {
  spdlog::logger& logger = Logger();
  if (!logger.should_log(level_)) return;
  std::string text = text_.str();
  while (!text.empty() && text.back() == '\n') text.pop_back();
  logger.log(level_, "{}", text);
}

}  // namespace gtgen::logging
