// The run directory's record of both topics (monitor/include/l2f/monitor/recorder.hpp).
#include "l2f/monitor/recorder.hpp"

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace l2f::monitor {
namespace {

std::ofstream open_append(const std::string& path) {
  std::ofstream out(path, std::ios::app);
  if (!out) throw std::runtime_error("cannot open " + path + ": " + std::strerror(errno));
  return out;
}

}  // namespace

RunRecorder::RunRecorder(const std::string& directory)
    : metrics_(open_append(directory + "/metrics.jsonl")),
      status_(open_append(directory + "/status.jsonl")),
      curve_(directory, true) {}

void RunRecorder::on_heartbeat(const Heartbeat& heartbeat) {
  status_ << to_json(heartbeat).dump() << '\n' << std::flush;
}

void RunRecorder::on_lost(const ProcessRow& row, double now_s) {
  status_ << lost_json(row, now_s).dump() << '\n' << std::flush;
}

void RunRecorder::on_metrics(const MetricsSample& metrics, const ProcessTable& table) {
  metrics_ << to_json(metrics).dump() << '\n' << std::flush;
  if (metrics.source_role == "learner") curve_.write(curve_record(metrics, table));
}

}  // namespace l2f::monitor
