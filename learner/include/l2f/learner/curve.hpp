// The learning curve of a run, one schema for both ways to train: l2f-train writes it from the
// trainer, and l2f-monitor --record-dir from the learner's metrics on the metrics topic (the
// service). Each record goes to DIR/curve.jsonl (one JSON object a line) and DIR/curve.csv (one
// row, scalars only, a header line first: loadable by pandas or a spreadsheet without code).
// The keys are the learner's metric names (learner/src/service.cpp) where both have the quantity.
#pragma once

#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace l2f::learner {

// One record. NaN stands for "not available" (JSON null, an empty CSV cell): no episode ended
// in the interval, no update yet, or a quantity this way of training does not have (l2f-train
// publishes no policy versions).
struct CurveRecord {
  // Environment steps inserted into replay [steps].
  std::uint64_t step = 0;
  // Training wall time, resumed runs included [s].
  double wall_s = 0;
  // Environment steps per second since the previous record [1/s].
  double transitions_per_s = std::nan("");
  // Episodes that ended since the previous record, and their mean length [steps].
  std::uint64_t episodes = 0;
  double mean_episode_steps = std::nan("");
  std::uint64_t critic_updates = 0;
  std::uint64_t actor_updates = 0;
  // Mean squared TD error of the two critics, and -Q1(s, actor(s)), of the latest updates.
  double critic_loss = std::nan("");
  double actor_loss = std::nan("");
  // Version of the newest published policy (the service).
  double policy_version = std::nan("");
  // Survival rate of the newest validation evaluation (FACTS section 9 rules, validation starts).
  double validation_survival_rate = std::nan("");
  // What the networks believe (l2f/learner/diagnostics.hpp): min(Q1, Q2) at the probe's start
  // states, mean and lowest [discounted steps, at most 1 / (1 - gamma)], and the fraction of the
  // actor's action components saturated on replay states.
  double start_q_mean = std::nan("");
  double start_q_min = std::nan("");
  double actor_saturation = std::nan("");
  // Mean TD target y of the latest critic update's minibatch [discounted steps].
  double mean_target_q = std::nan("");
  // How the episodes since the previous record ended [episodes]: terminated by the position
  // limit (the box), the linear or angular velocity limit, the position or orientation error
  // integral (FACTS section 3), or truncated at the step limit. The evaluation (FACTS section 9)
  // terminates by the limits only, so a training run whose episodes end by the integrals says
  // little about the box. l2f-train counts what its actor's environments report; the service's
  // learner, told only that an episode terminated, reads why from the final step's next state
  // (termination_of_critic_observation in l2f/environment.hpp).
  double episodes_terminated_position = std::nan("");
  double episodes_terminated_linear_velocity = std::nan("");
  double episodes_terminated_angular_velocity = std::nan("");
  double episodes_terminated_position_error_integral = std::nan("");
  double episodes_terminated_orientation_error_integral = std::nan("");
  double episodes_truncated = std::nan("");
};

// The column names, in order: the CSV header and the JSON keys.
const std::vector<std::string>& curve_columns();
std::string to_json_line(const CurveRecord& record);
std::string to_csv_row(const CurveRecord& record);

class CurveWriter {
 public:
  // Opens DIR/curve.jsonl and DIR/curve.csv; `append` continues existing files (a resumed
  // run), else they start afresh. Throws std::runtime_error naming the file.
  CurveWriter(const std::string& directory, bool append);
  // Writes and flushes one record to both files.
  void write(const CurveRecord& record);

 private:
  std::ofstream jsonl_, csv_;
};

}  // namespace l2f::learner
