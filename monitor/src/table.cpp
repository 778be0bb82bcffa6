// The monitor's table (monitor/include/l2f/monitor/table.hpp).
#include "l2f/monitor/table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace l2f::monitor {
namespace {

int role_rank(const std::string& role) {
  if (role == "learner") return 0;
  if (role == "actor") return 1;
  if (role == "evaluator") return 2;
  return 3;
}

bool id_less(const std::string& a, const std::string& b) {
  const bool na = !a.empty() && std::all_of(a.begin(), a.end(), ::isdigit);
  const bool nb = !b.empty() && std::all_of(b.begin(), b.end(), ::isdigit);
  if (na && nb && a.size() != b.size()) return a.size() < b.size();
  return a < b;
}

// JSON cannot hold NaN: "not available" values become null.
nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string format_value(const std::map<std::string, double>& m, const std::string& name, const char* format) {
  const auto it = m.find(name);
  if (it == m.end() || !std::isfinite(it->second)) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, it->second);
  return buffer;
}

}  // namespace

void ProcessTable::on_heartbeat(const Heartbeat& heartbeat, double now_s) {
  auto& row = rows_[key(heartbeat.role, heartbeat.id)];
  row.role = heartbeat.role;
  row.id = heartbeat.id;
  row.state = heartbeat.state;
  row.host = heartbeat.host;
  row.process_id = heartbeat.process_id;
  row.policy_version = heartbeat.policy_version;
  row.step = heartbeat.step;
  row.heartbeat_period_s = heartbeat.heartbeat_period_s;
  row.last_heartbeat_s = now_s;
  row.lost = false;
}

void ProcessTable::on_metrics(const MetricsSample& metrics, double now_s) {
  auto& row = rows_[key(metrics.source_role, metrics.source_id)];
  if (row.role.empty()) {
    row.role = metrics.source_role;
    row.id = metrics.source_id;
    row.state = "unknown";
  }
  for (const auto& [name, value] : metrics.values) row.metrics[name] = value;
  row.last_metrics_s = now_s;
  if (metrics.source_role == "evaluator" && row.metrics.count("survival_rate")) {
    last_evaluation_.clear();
    for (const auto& [name, value] : metrics.values) last_evaluation_[name] = value;
    last_evaluation_step_ = metrics.training_step;
  }
}

std::vector<ProcessRow> ProcessTable::refresh(double now_s) {
  std::vector<ProcessRow> newly_lost;
  for (auto& [k, row] : rows_) {
    if (row.lost || row.last_heartbeat_s == 0) continue;
    if (now_s - row.last_heartbeat_s > missed_for_lost_ * row.heartbeat_period_s) {
      row.lost = true;
      newly_lost.push_back(row);
    }
  }
  return newly_lost;
}

std::vector<ProcessRow> ProcessTable::rows() const {
  std::vector<ProcessRow> out;
  for (const auto& [k, row] : rows_) out.push_back(row);
  std::sort(out.begin(), out.end(), [](const ProcessRow& a, const ProcessRow& b) {
    if (role_rank(a.role) != role_rank(b.role)) return role_rank(a.role) < role_rank(b.role);
    if (a.role != b.role) return a.role < b.role;
    return id_less(a.id, b.id);
  });
  return out;
}

std::string ProcessTable::render(double now_s) const {
  std::ostringstream os;
  char line[256];
  std::snprintf(line, sizeof line, "%-10s %-4s %-18s %10s %7s %12s %10s %9s %s\n", "role", "id", "state", "step",
                "policy", "steps/s", "ep. len", "age [s]", "host:pid");
  os << line;
  for (const auto& row : rows()) {
    const std::string rate = row.role == "learner" ? format_value(row.metrics, "transitions_per_s", "%.0f")
                                                   : format_value(row.metrics, "steps_per_s", "%.0f");
    const std::string state = row.lost ? "LOST" : row.state;
    const double age = row.last_heartbeat_s > 0 ? now_s - row.last_heartbeat_s : NAN;
    std::snprintf(line, sizeof line, "%-10s %-4s %-18s %10llu %7llu %12s %10s %9.1f %s:%u\n", row.role.c_str(),
                  row.id.c_str(), state.c_str(), static_cast<unsigned long long>(row.step),
                  static_cast<unsigned long long>(row.policy_version), rate.c_str(),
                  format_value(row.metrics, "mean_episode_steps", "%.1f").c_str(), age, row.host.c_str(),
                  row.process_id);
    os << line;
  }
  if (!last_evaluation_.empty()) {
    os << "last evaluation at step " << last_evaluation_step_ << ": survival "
       << format_value(last_evaluation_, "survival_rate", "%.2f") << ", mean length "
       << format_value(last_evaluation_, "mean_episode_steps", "%.1f") << ", position rmse "
       << format_value(last_evaluation_, "position_rmse_m", "%.3f") << " m, final error "
       << format_value(last_evaluation_, "final_position_error_m", "%.3f") << " m";
    // A hover evaluator that keeps the run's best validated policy says which one it is.
    if (last_evaluation_.count("best_policy_version"))
      os << "; best so far: version " << format_value(last_evaluation_, "best_policy_version", "%.0f") << ", survival "
         << format_value(last_evaluation_, "best_survival_rate", "%.2f");
    os << "\n";
  }
  return os.str();
}

nlohmann::json ProcessTable::to_json(double now_s) const {
  nlohmann::json processes = nlohmann::json::array();
  for (const auto& row : rows()) {
    nlohmann::json metrics = nlohmann::json::object();
    for (const auto& [name, value] : row.metrics) metrics[name] = number_or_null(value);
    processes.push_back({{"role", row.role},
                         {"id", row.id},
                         {"state", row.lost ? "lost" : row.state},
                         {"step", row.step},
                         {"policy_version", row.policy_version},
                         {"host", row.host},
                         {"process_id", row.process_id},
                         {"heartbeat_age_s", row.last_heartbeat_s > 0 ? number_or_null(now_s - row.last_heartbeat_s)
                                                                       : nlohmann::json(nullptr)},
                         {"metrics", metrics}});
  }
  nlohmann::json evaluation = nlohmann::json::object();
  for (const auto& [name, value] : last_evaluation_) evaluation[name] = number_or_null(value);
  return {{"time_s", now_s}, {"processes", processes}, {"last_evaluation", evaluation}};
}

nlohmann::json to_json(const Heartbeat& s) {
  return {{"topic", "status"},       {"role", s.role},   {"id", s.id},
          {"state", s.state},        {"step", s.step},   {"policy_version", s.policy_version},
          {"time_s", s.time_s},      {"host", s.host},   {"process_id", s.process_id},
          {"heartbeat_period_s", s.heartbeat_period_s}};
}

nlohmann::json to_json(const MetricsSample& m) {
  nlohmann::json values = nlohmann::json::object();
  for (const auto& [name, value] : m.values) values[name] = number_or_null(value);
  return {{"topic", "metrics"}, {"role", m.source_role}, {"id", m.source_id},
          {"time_s", m.time_s},  {"step", m.training_step}, {"values", values}};
}

nlohmann::json lost_json(const ProcessRow& row, double now_s) {
  return {{"topic", "lost"}, {"role", row.role}, {"id", row.id}, {"time_s", now_s}};
}

namespace {

double value_or_nan(const std::map<std::string, double>& m, const std::string& name) {
  const auto it = m.find(name);
  return it == m.end() ? std::nan("") : it->second;
}

std::uint64_t count_of(double v) { return std::isfinite(v) && v > 0 ? static_cast<std::uint64_t>(v) : 0; }

}  // namespace

learner::Progress service_progress(const ProcessTable& table) {
  learner::Progress p;
  p.validation_survival_rate = value_or_nan(table.last_evaluation(), "survival_rate");
  const auto rows = table.rows();
  const auto learner = std::find_if(rows.begin(), rows.end(), [](const ProcessRow& r) { return r.role == "learner"; });
  if (learner == rows.end()) {
    p.state = "waiting for the learner";
    return p;
  }
  p.state = learner->lost ? "learner lost" : learner->state;
  p.step = std::max<std::uint64_t>(learner->step, count_of(value_or_nan(learner->metrics, "steps_ingested")));
  p.total_steps = count_of(value_or_nan(learner->metrics, "total_steps"));
  p.steps_per_s = value_or_nan(learner->metrics, "transitions_per_s");
  p.elapsed_s = std::max(0.0, value_or_nan(learner->metrics, "wall_s"));
  if (!std::isfinite(p.elapsed_s)) p.elapsed_s = 0;
  p.policy_version = static_cast<double>(learner->policy_version);
  return p;
}

learner::CurveRecord curve_record(const MetricsSample& m, const ProcessTable& table) {
  std::map<std::string, double> v(m.values.begin(), m.values.end());
  learner::CurveRecord r;
  r.step = count_of(value_or_nan(v, "steps_ingested"));
  if (r.step == 0) r.step = m.training_step;
  r.wall_s = value_or_nan(v, "wall_s");
  r.transitions_per_s = value_or_nan(v, "transitions_per_s");
  r.episodes = count_of(value_or_nan(v, "episodes"));
  r.mean_episode_steps = value_or_nan(v, "mean_episode_steps");
  r.critic_updates = count_of(value_or_nan(v, "critic_updates"));
  r.actor_updates = count_of(value_or_nan(v, "actor_updates"));
  r.critic_loss = value_or_nan(v, "critic_loss");
  r.actor_loss = value_or_nan(v, "actor_loss");
  r.policy_version = value_or_nan(v, "policy_version");
  r.validation_survival_rate = value_or_nan(table.last_evaluation(), "survival_rate");
  r.start_q_mean = value_or_nan(v, "start_q_mean");
  r.start_q_min = value_or_nan(v, "start_q_min");
  r.actor_saturation = value_or_nan(v, "actor_saturation");
  r.mean_target_q = value_or_nan(v, "mean_target_q");
  r.episodes_terminated_position = value_or_nan(v, "episodes_terminated_position");
  r.episodes_terminated_linear_velocity = value_or_nan(v, "episodes_terminated_linear_velocity");
  r.episodes_terminated_angular_velocity = value_or_nan(v, "episodes_terminated_angular_velocity");
  r.episodes_terminated_position_error_integral = value_or_nan(v, "episodes_terminated_position_error_integral");
  r.episodes_terminated_orientation_error_integral = value_or_nan(v, "episodes_terminated_orientation_error_integral");
  r.episodes_truncated = value_or_nan(v, "episodes_truncated");
  return r;
}

}  // namespace l2f::monitor
