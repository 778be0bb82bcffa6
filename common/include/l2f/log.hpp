// One log format for every l2f process: "2026-12-13 19:24:00.123 [learner 0] [info] message".
#pragma once

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <string>

namespace l2f {

// Sets the default spdlog logger's format and level ("trace" ... "off"); `role` and `id` name
// the process in every line so interleaved logs of several processes stay readable.
void setup_logging(const std::string& role, const std::string& id = "", const std::string& level = "info");

// What this process has used so far (getrusage(RUSAGE_SELF)): CPU seconds over all its threads
// in user and in kernel mode, and its peak resident set.
struct ProcessResources {
  double user_cpu_s = 0;
  double system_cpu_s = 0;
  double max_resident_mb = 0;
};
ProcessResources process_resources();

// Logs process_resources() as one info line, "resources: 21.4 s user CPU, 0.6 s system CPU,
// 245.1 MB max resident". Every process of the service logs it as it stops, so that a run's logs
// say which process took the machine's cores (bench/service_bar.sh adds them up per pair).
void log_process_resources();

// Warnings about what arrives from outside (rejected samples, conflicting streams) at a bounded
// rate: per key (e.g. a rejection reason; keep the key set small) at most one line per
// `period`, which also says how many were held back since the previous line. A flood of bad
// input cannot fill the log or slow the process down.
class RateLimitedLog {
 public:
  explicit RateLimitedLog(std::chrono::milliseconds period = std::chrono::seconds(1)) : period_(period) {}
  // Logs `text` at warn level unless `key` logged less than `period` ago; returns whether it did.
  bool warn(const std::string& key, const std::string& text);

 private:
  struct Entry {
    std::chrono::steady_clock::time_point last{};
    std::uint64_t held_back = 0;
    bool logged = false;
  };
  std::chrono::milliseconds period_;
  std::map<std::string, Entry> entries_;
};

}  // namespace l2f
