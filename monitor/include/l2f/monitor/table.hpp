// What l2f-monitor shows: one row per process from its heartbeats and its newest metrics, with
// processes whose heartbeats stopped marked lost. Pure: fed with decoded samples.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "l2f/learner/curve.hpp"
#include "l2f/learner/progress.hpp"
#include "l2f/monitor/feed.hpp"

namespace l2f::monitor {

struct ProcessRow {
  std::string role;
  std::string id;
  std::string state;
  std::string host;
  std::uint32_t process_id = 0;
  std::uint64_t policy_version = 0;
  std::uint64_t step = 0;
  double heartbeat_period_s = 1;
  // Local receive time of the last heartbeat [s]; 0 before the first one.
  double last_heartbeat_s = 0;
  bool lost = false;
  // Newest value of every metric the process published, and when it arrived [s].
  std::map<std::string, double> metrics;
  double last_metrics_s = 0;
};

class ProcessTable {
 public:
  // A process is lost after this many heartbeat periods without a heartbeat.
  explicit ProcessTable(double heartbeats_missed_for_lost = 3) : missed_for_lost_(heartbeats_missed_for_lost) {}

  void on_heartbeat(const Heartbeat& heartbeat, double now_s);
  void on_metrics(const MetricsSample& metrics, double now_s);
  // Marks processes lost whose heartbeats stopped; returns the rows that became lost.
  std::vector<ProcessRow> refresh(double now_s);

  // Learner first, then actors, evaluators, others; ids in numeric order where they are numbers.
  std::vector<ProcessRow> rows() const;
  // The newest evaluation result published by an evaluator (empty when none yet).
  const std::map<std::string, double>& last_evaluation() const { return last_evaluation_; }
  std::uint64_t last_evaluation_step() const { return last_evaluation_step_; }

  // A fixed-width text table for a terminal.
  std::string render(double now_s) const;
  nlohmann::json to_json(double now_s) const;

 private:
  static std::string key(const std::string& role, const std::string& id) { return role + "/" + id; }
  double missed_for_lost_;
  std::map<std::string, ProcessRow> rows_;
  std::map<std::string, double> last_evaluation_;
  std::uint64_t last_evaluation_step_ = 0;
};

// The service's progress line (l2f/learner/progress.hpp) from the table: the learner's step,
// step target, rate, wall time and policy version, and the newest evaluation's survival rate;
// "waiting for the learner" before the learner has been heard.
learner::Progress service_progress(const ProcessTable& table);

// The learning-curve record of one learner metrics sample (same schema as l2f-train's,
// l2f/learner/curve.hpp), with the newest validation survival of `table`.
learner::CurveRecord curve_record(const MetricsSample& learner_metrics, const ProcessTable& table);

// One line of --json and of the run directory's records: {"topic": "status", ...},
// {"topic": "metrics", ...} and {"topic": "lost", ...}.
nlohmann::json to_json(const Heartbeat& heartbeat);
nlohmann::json to_json(const MetricsSample& metrics);
nlohmann::json lost_json(const ProcessRow& row, double now_s);

}  // namespace l2f::monitor
