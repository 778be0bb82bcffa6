// The evaluation protocol (FACTS.md section 9): a deterministic policy flown from a fixed set of
// sampled starts, and the statistics every benchmark and bar is stated in. Pure: no I/O. The
// rollouts themselves are the actor's environment loop (evaluate_policy in
// l2f/actor/evaluation.hpp).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "config.pb.h"
#include "l2f/environment.hpp"

namespace l2f {

// Maps actor observations (obs_size x N, column-major, one column per environment) to actions
// (4 x N). Must be deterministic (no exploration noise, FACTS section 9). `actions` arrives
// sized 4 x N; a policy that leaves it another shape is an error (std::invalid_argument).
using BatchPolicy = std::function<void(const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions)>;

struct EvaluationOptions {
  int episodes = 100;
  // Fixed evaluation seed, independent of the training seed: episode i draws its start,
  // disturbance and observation noise from Rng::derived(seed, i), so every policy meets the
  // same starts (FACTS section 9).
  std::uint64_t seed = 0;
  // Keep every episode's positions in the result (for plots); the statistics never need it.
  bool record_trajectories = false;
  // FACTS section 9 flies with the actor's observation noise and the per-episode disturbance.
  // The reference's own evaluation program (l2f-constant-reward src/evaluate_actor.cpp:
  // DEACTIVATE_OBSERVATION_NOISE and DISABLE_DISTURBANCES, both true) flew without either, so
  // its published survival and final errors are comparable only with both off. Off, the random
  // streams still draw them (as zeros), so the starts stay the same 100.
  bool observation_noise = true;
  bool disturbances = true;
};

// What one episode visited: the state after every step (the start itself is not counted).
struct EpisodeRecord {
  // World-frame position after each step [m].
  std::vector<std::array<float, 3>> position_m;
  // Linear speed ||v|| after each step [m/s].
  std::vector<float> speed_mps;
  // Why it ended; kNone when it reached the step limit (or was cut short by the caller).
  Termination termination = Termination::kNone;

  std::uint32_t steps() const { return static_cast<std::uint32_t>(position_m.size()); }
};

struct EvaluationResult {
  int episodes = 0;
  std::uint32_t episode_step_limit = 0;
  // Fraction of episodes that reached the step limit without termination; a termination on
  // the last step counts as termination (FACTS section 9).
  double survival_rate = 0;
  double mean_episode_steps = 0;
  // sqrt(mean ||p||^2) over every step of every episode [m] (non-finite states of a diverged
  // episode are left out of this and of the moments below).
  double position_rmse_m = 0;
  // Mean over surviving episodes of the mean ||p|| over their last 100 steps [m]; none when no
  // episode survived (JSON null).
  std::optional<double> final_position_error_m;
  // Statistics of the xy-projection of every visited position (Figure 2 of the paper) [m],
  // population moments: mean (x, y), standard deviation (x, y), covariance (var x, cov xy, var y)
  // [m^2].
  std::array<double, 2> xy_mean{};
  std::array<double, 2> xy_std{};
  std::array<double, 3> xy_cov{};
  // Mean ||v|| over every step of every episode [m/s].
  double mean_speed_mps = 0;
  // Steps of each episode, in episode order.
  std::vector<std::uint32_t> episode_steps;
  // Episodes that ended by each termination reason (termination_name), only reasons that occur.
  std::map<std::string, int> termination_counts;
  // Positions after every step of each episode when EvaluationOptions::record_trajectories.
  std::vector<std::vector<std::array<float, 3>>> trajectories_m;
};

// The statistics above from recorded episodes (separate from the rollout so that they can be
// checked on synthetic paths). Episodes with zero steps count as terminated at step 0.
EvaluationResult summarize_episodes(const std::vector<EpisodeRecord>& episodes, std::uint32_t episode_step_limit,
                                    bool keep_trajectories);

// JSON of the result: every field above by name (final_position_error_m null when missing),
// trajectories as {"x": [...], "y": [...], "z": [...]} per episode in millimetre resolution
// (only when recorded).
nlohmann::json to_json(const EvaluationResult& result);

}  // namespace l2f
