#include "l2f/idl/reporter.hpp"

#include <unistd.h>

#include "l2f/idl/topics.hpp"

namespace l2f::idl {

double wall_time_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

namespace {
std::string host_name() {
  char buffer[256] = {};
  if (::gethostname(buffer, sizeof buffer - 1) != 0) return "unknown";
  return buffer;
}
}  // namespace

ProcessReporter::ProcessReporter(const dds::Participant& participant, std::string role, std::string id,
                                 double heartbeat_period_s)
    : role_(std::move(role)),
      id_(std::move(id)),
      host_(host_name()),
      heartbeat_period_s_(heartbeat_period_s),
      status_topic_(status_topic(participant)),
      metrics_topic_(metrics_topic(participant)),
      status_writer_(participant, status_topic_, status_qos()),
      metrics_writer_(participant, metrics_topic_, metrics_qos()),
      status_sample_(l2f_wire_Status_desc),
      metrics_sample_(l2f_wire_Metrics_desc) {}

void ProcessReporter::heartbeat(const std::string& state, std::uint64_t policy_version, std::uint64_t step, bool force) {
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_heartbeat_ < std::chrono::duration<double>(heartbeat_period_s_)) return;
  last_heartbeat_ = now;
  Status status;
  status.role = role_;
  status.id = id_;
  status.state = state;
  status.policy_version = policy_version;
  status.step = step;
  status.time_s = wall_time_s();
  status.heartbeat_period_s = heartbeat_period_s_;
  status.process_id = static_cast<std::uint32_t>(::getpid());
  status.host = host_;
  to_wire(status, *status_sample_);
  status_writer_.try_write(status_sample_.get());
}

void ProcessReporter::publish_metrics(std::uint64_t training_step,
                                      const std::vector<std::pair<std::string, double>>& values) {
  Metrics metrics;
  metrics.source_role = role_;
  metrics.source_id = id_;
  metrics.time_s = wall_time_s();
  metrics.training_step = training_step;
  metrics.values = values;
  to_wire(metrics, *metrics_sample_);
  metrics_writer_.try_write(metrics_sample_.get());
}

}  // namespace l2f::idl
