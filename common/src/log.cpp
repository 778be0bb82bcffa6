#include "l2f/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <sys/resource.h>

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

ProcessResources process_resources() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return {};
  const auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  ProcessResources r;
  r.user_cpu_s = seconds(usage.ru_utime);
  r.system_cpu_s = seconds(usage.ru_stime);
  r.max_resident_mb = static_cast<double>(usage.ru_maxrss) * 1024.0 / 1e6;  // ru_maxrss: KiB on Linux
  return r;
}

void log_process_resources() {
  const ProcessResources r = process_resources();
  spdlog::info("resources: {:.2f} s user CPU, {:.2f} s system CPU, {:.1f} MB max resident", r.user_cpu_s,
               r.system_cpu_s, r.max_resident_mb);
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
