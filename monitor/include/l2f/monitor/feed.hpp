// What l2f-monitor receives, as domain types, and the transport interface it receives them
// through. The DDS implementation (status and metrics topics) is l2f/monitor/dds_feed.hpp; tests
// feed the monitor in-process.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace l2f::monitor {

// One heartbeat of a process (what the status topic carries, idl/status.idl).
struct Heartbeat {
  std::string role;   // "learner", "actor", "evaluator", "monitor", ...
  std::string id;
  std::string state;  // e.g. "waiting_for_policy", "running", "stopping"
  std::uint64_t policy_version = 0;
  std::uint64_t step = 0;
  double time_s = 0;              // when the process sent it [s since the Unix epoch]
  double heartbeat_period_s = 1;  // [s]
  std::uint32_t process_id = 0;
  std::string host;
};

// One metrics sample of a process (what the metrics topic carries, idl/metrics.idl).
struct MetricsSample {
  std::string source_role;
  std::string source_id;
  double time_s = 0;  // [s since the Unix epoch]
  std::uint64_t training_step = 0;
  // Name (unit as suffix) and value, in the order published; NaN stands for "not available".
  std::vector<std::pair<std::string, double>> values;
};

// What arrived since the previous take.
struct FeedSamples {
  std::vector<Heartbeat> heartbeats;
  std::vector<MetricsSample> metrics;
  // Samples that arrived but were refused as malformed (they reach neither vector).
  std::uint64_t rejected = 0;
};

class MonitorFeed {
 public:
  virtual ~MonitorFeed() = default;
  // Replaces `out` with everything that arrived since the previous call, heartbeats and metrics
  // each in arrival order.
  virtual void take(FeedSamples& out) = 0;
  // Returns when a sample is there to take, interrupt() was called, or `timeout` has passed.
  virtual void wait(std::chrono::milliseconds timeout) = 0;
  // Ends the current and every later wait() at once; callable from any thread (a shutdown
  // request).
  virtual void interrupt() = 0;
};

}  // namespace l2f::monitor
