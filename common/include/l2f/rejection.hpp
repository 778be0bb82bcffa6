// Why a received sample was refused. Converters from wire samples (l2f/idl/*) and the checks of
// their contents never throw and never crash on malformed input: they return a Rejection, which the process counts by `reason` and logs at
// a bounded rate (l2f::RateLimitedLog).
#pragma once

#include <optional>
#include <string>

namespace l2f {

struct Rejection {
  // Short stable key for counting and metrics names, e.g. "non_finite", "weights_size".
  std::string reason;
  // Where and what, e.g. "steps[3].critic_observation[7] = nan".
  std::string detail;
};

// Empty when the sample was accepted.
using RejectionOr = std::optional<Rejection>;

// Reasons of the physical checks of transitions (check_steps in l2f/transition_batch.hpp); the
// structural reasons of each converter are listed beside its from_wire.
namespace reason {
inline constexpr const char* kRewardNotConstant = "reward_not_constant";
inline constexpr const char* kOutOfBounds = "out_of_bounds";
inline constexpr const char* kRotationNotUnit = "rotation_not_unit";
inline constexpr const char* kActionRange = "action_range";
inline constexpr const char* kInconsistentFlags = "inconsistent_flags";
inline constexpr const char* kActorIdRange = "actor_id_range";
inline constexpr const char* kEnvIdRange = "env_id_range";
inline constexpr const char* kStepInEpisodeRange = "step_in_episode_range";
}  // namespace reason

}  // namespace l2f
