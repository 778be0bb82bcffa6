// Which starts of the evaluation protocol (FACTS.md section 9) can be saved at all on an
// airframe? For each start the geometric controller (geometric_controller.hpp, with
// torque-priority mixing) is flown exactly as evaluate_policy flies a policy (the same start,
// disturbance and observation noise, the same termination); for a start it loses, its gains
// are searched for that start alone by the cross-entropy method. A start some gains save is
// recoverable by a controller reading the actor's observation: a learned policy that loses it
// fails by learning, not by physics. A start no gains save is left open (the search is not a
// proof). Pure: no I/O.
#pragma once

#include <cstdint>
#include <vector>

#include "l2f/environment.hpp"
#include "l2f/evaluation.hpp"
#include "l2f/evaluator/geometric_controller.hpp"

namespace l2f::evaluator {

struct RecoverabilityOptions {
  // The protocol's starts: episodes, evaluation seed, noise and disturbances (FACTS section 9).
  EvaluationOptions evaluation;
  // The gains every start is flown with first (torque_priority is forced on).
  GeometricControllerGains initial_gains;
  // Cross-entropy search per lost start: rounds, candidates per round, elite count, seed.
  int search_rounds = 25;
  int population = 64;
  int elites = 8;
  std::uint64_t search_seed = 1;
};

struct StartRecovery {
  int episode = 0;
  // Steps flown (as evaluate_policy counts them) with the initial gains and with the best gains
  // found, and whether each survived to the step limit.
  std::uint32_t initial_steps = 0;
  std::uint32_t best_steps = 0;
  bool initial_saved = false;
  bool saved = false;
  GeometricControllerGains best_gains;
  // The start: height [m], vertical speed [m/s], tilt from upright [rad].
  float start_height_m = 0, start_vertical_speed_mps = 0, start_tilt_rad = 0;
};

struct RecoverabilityResult {
  std::vector<StartRecovery> starts;
  int saved_by_initial_gains = 0;
  int saved = 0;  // by the initial or by searched gains
};

// Steps the geometric controller with `gains` flies in protocol episode `episode`, counted as
// evaluate_policy counts its episode `episode` (the step limit: survived).
std::uint32_t fly_start(const EnvironmentParameters<float>& parameters, const EvaluationOptions& evaluation,
                        int episode, const GeometricControllerGains& gains);

// Throws std::invalid_argument on options outside their ranges (episodes, rounds, population,
// elites).
RecoverabilityResult search_recoverability(const EnvironmentParameters<float>& parameters,
                                           const RecoverabilityOptions& options);

}  // namespace l2f::evaluator
