// What a run directory keeps of the status and metrics topics (l2f-monitor --record-dir):
// DIR/metrics.jsonl (every metrics sample), DIR/status.jsonl (heartbeats and processes lost),
// and the learner's learning curve in DIR/curve.jsonl and DIR/curve.csv. Appends to what is
// there (a resumed run continues its files).
#pragma once

#include <fstream>
#include <string>

#include "l2f/learner/curve.hpp"
#include "l2f/monitor/feed.hpp"
#include "l2f/monitor/table.hpp"

namespace l2f::monitor {

class RunRecorder {
 public:
  // Throws std::runtime_error naming the file it cannot open.
  explicit RunRecorder(const std::string& directory);
  void on_heartbeat(const Heartbeat& heartbeat);
  void on_lost(const ProcessRow& row, double now_s);
  // `table` already holds the sample.
  void on_metrics(const MetricsSample& metrics, const ProcessTable& table);

 private:
  std::ofstream metrics_, status_;
  learner::CurveWriter curve_;
};

}  // namespace l2f::monitor
