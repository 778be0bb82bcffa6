// l2f-train as one function: a fresh or resumed Trainer, its outputs (curve, checkpoints,
// policy), the optional best-policy keeping of deploy/train.sh (the evaluator's keeper and
// finish_run) and the final JSON line. learner/apps/l2f-train.cpp only parses flags into it.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace l2f::learner {

struct TrainCommand {
  // Run config (text proto); required unless resuming, and then it must match the stored one.
  std::string config_path;
  std::string out_directory;
  std::string resume_path;
  std::uint64_t seed = 0;
  // Total environment steps (0: the config's total_steps).
  std::uint64_t steps = 0;
  // Periodic checkpoints every this many steps (unset: the config's
  // service.checkpoint_interval_steps; 0: none).
  std::optional<std::uint64_t> checkpoint_interval_steps;
  // Update threads; unset: 2, or with resume_path the stored count.
  std::optional<int> workers;
  bool checkpoint_replay = true;
  bool durable_checkpoints = true;
  bool evaluate = true;
  bool reuse_critic_batch = true;
  bool deploy_actor_target = true;
  // Every this many steps keep the best validated policy, and deliver by finish_run (0: off).
  std::uint64_t keep_best_every_steps = 0;
};

// Trains, writes DIR/policy.pb, DIR/checkpoint.pb, DIR/curve.{jsonl,csv} (and with keeping
// DIR/best_policy.pb, DIR/eval.json), and returns the final line: steps, wall_s, the final
// evaluation (FACTS section 9) of the deployed and of the other actor, the delivered policy, the
// update counts, and the process's CPU seconds and peak resident set (cpu_s, max_resident_mb).
// `stop_requested` is polled between steps (null: never). Throws on bad
// input (a config that differs from the resumed one, a broken checkpoint) and I/O failure.
nlohmann::json run_train_command(const TrainCommand& command, const std::function<bool()>& stop_requested);

}  // namespace l2f::learner
