// What every l2f process says about itself: heartbeats on the status topic and named values on
// the metrics topic, from one participant.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/status.hpp"

namespace l2f::idl {

class ProcessReporter {
 public:
  ProcessReporter(const dds::Participant& participant, std::string role, std::string id,
                  double heartbeat_period_s = 0.5);

  // Publishes a heartbeat when the period has passed since the last one (or `force`).
  void heartbeat(const std::string& state, std::uint64_t policy_version, std::uint64_t step, bool force = false);
  void publish_metrics(std::uint64_t training_step, const std::vector<std::pair<std::string, double>>& values);

  const std::string& role() const { return role_; }
  const std::string& id() const { return id_; }

 private:
  std::string role_, id_, host_;
  double heartbeat_period_s_;
  std::chrono::steady_clock::time_point last_heartbeat_{};
  dds::Topic status_topic_, metrics_topic_;
  dds::Writer status_writer_, metrics_writer_;
  dds::OwnedSample<l2f_wire_Status> status_sample_;
  dds::OwnedSample<l2f_wire_Metrics> metrics_sample_;
};

// Wall-clock time [s since the Unix epoch].
double wall_time_s();

}  // namespace l2f::idl
