// A batch of transitions as the learner takes it from any actor, and the checks of what its steps
// may hold. Pure (no DDS): the wire conversion is l2f/idl/transitions.hpp.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "config.pb.h"
#include "l2f/rejection.hpp"
#include "l2f/step_record.hpp"

namespace l2f {

// What a batch says about its steps as a whole.
struct TransitionBatchHeader {
  std::string run_id;
  std::uint32_t actor_id = 0;
  std::uint64_t batch_sequence_number = 0;  // 0, 1, 2, ... per actor
  std::uint64_t policy_version = 0;         // policy that chose the actions
  std::uint64_t environment_hash = 0;       // l2f::config::environment_hash
  // Start time of the actor process [ns since the Unix epoch]; sequence numbers count within
  // one incarnation, so a restarted actor with the same id starts a new stream.
  std::uint64_t actor_incarnation = 0;
};

// Largest batch a receiver accepts (an actor sends 64 steps per batch by default).
inline constexpr std::uint32_t kMaxStepsPerBatch = 16384;

// What a transition of the configured environment can hold, derived from the run configuration
// (termination limits, initial-state ranges, noise, airframe and the reward), so the bounds
// follow the config when airframes become data or references move. An element x_i is within
// bounds when |x_i| <= bound_i. A step's observations are those of a state the episode had not
// ended in (within the termination limits, or an initial state), plus the observation noise;
// the next observations of a final step lie one simulation step past the limits at most.
struct TransitionBounds {
  std::array<float, 18> actor_state{};
  std::array<float, 30> critic_observation{};
  std::array<float, 18> next_actor_state{};
  std::array<float, 30> next_critic_observation{};
  // Each row of the critic's (noise-free) rotation matrix has a squared norm within this of 1
  // (the rotation of a unit quaternion).
  float rotation_row_tolerance = 1e-3f;
  // The reward of a step is exactly `reward` (paper equation 1: constant), or
  // `terminal_reward` on a terminated step.
  float reward = 1, terminal_reward = 1;
  std::uint32_t max_actors = 0, max_envs_per_actor = 0;
  // step_in_episode < episode_step_limit; a truncated step is the limit's last step.
  std::uint32_t episode_step_limit = 0;
};

// The bounds of `config`'s environment and service (max_actors, max_envs_per_actor).
TransitionBounds transition_bounds(const config::RunConfig& config);

// The physical and logical checks of decoded steps (from_wire checks only the structure).
// Rejections, in the order checked per step (named in l2f/idl/rejection.hpp):
//   actor_id_range          the batch's actor id >= max_actors
//   env_id_range            env_id >= max_envs_per_actor
//   inconsistent_flags      terminated and truncated both set
//   step_in_episode_range   step_in_episode >= episode_step_limit, a truncated step before the
//                           limit's last step, or a step at it that neither ends nor truncates
//   action_range            an action element or the initial history action outside [-1, 1]
//   reward_not_constant     a reward other than the configured constant
//   out_of_bounds           an observation element outside its bound (the detail names it)
//   rotation_not_unit       a critic rotation row whose squared norm is not 1 within tolerance
RejectionOr check_steps(const TransitionBounds& bounds, const TransitionBatchHeader& header,
                        std::span<const learner::StepRecord> steps);

}  // namespace l2f
