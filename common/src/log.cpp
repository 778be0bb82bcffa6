#include "l2f/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <stdexcept>

namespace l2f {

void setup_logging(const std::string& role, const std::string& id, const std::string& level) {
  auto logger = spdlog::stderr_color_mt("l2f." + role + (id.empty() ? "" : "." + id));
  const std::string name = id.empty() ? role : role + " " + id;
  logger->set_pattern("%Y-%m-%d %H:%M:%S.%e [" + name + "] [%l] %v");
  const auto parsed = spdlog::level::from_str(level);
  if (parsed == spdlog::level::off && level != "off") throw std::invalid_argument("unknown log level '" + level + "'");
  logger->set_level(parsed);
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

bool RateLimitedLog::warn(const std::string& key, const std::string& text) {
  const auto now = std::chrono::steady_clock::now();
  Entry& e = entries_[key];
  if (e.logged && now - e.last < period_) {
    ++e.held_back;
    return false;
  }
  if (e.held_back > 0)
    spdlog::warn("{} ({} more of '{}' since the previous line)", text, e.held_back, key);
  else
    spdlog::warn("{}", text);
  e.last = now;
  e.held_back = 0;
  e.logged = true;
  return true;
}

}  // namespace l2f
