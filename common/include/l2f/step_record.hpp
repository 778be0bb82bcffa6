// One environment step as an actor reports it: the record the replay buffer stores, the
// transitions topic carries (idl/transitions.idl) and the actor's adders write. Lives in common
// so that the wire converters do not depend on the learner.
#pragma once

#include <array>
#include <cstdint>

namespace l2f::learner {

// One environment step as an actor reports it (obs_t, a_t, r_t, flags; next obs explicit only
// when final).
struct StepRecord {
  std::uint32_t actor_id = 0, env_id = 0;
  std::uint64_t episode_id = 0;        // unique per (actor_id, env_id), rising
  std::uint32_t step_in_episode = 0;   // 0-based index of this transition in its episode
  std::array<float, 18> actor_state{}; // noisy p,R,v,w of obs_t (layout::kActorStateSize)
  std::array<float, 30> critic_observation{};  // privileged obs_t
  std::array<float, 4> action{};       // a_t as applied (after exploration noise, clamped to [-1,1])
  float reward = 1;
  bool terminated = false, truncated = false;
  float initial_history_action = 0;    // value of every history slot at the episode start
  std::array<float, 18> next_actor_state{};  // only meaningful if terminated || truncated
  std::array<float, 30> next_critic_observation{};
};

}  // namespace l2f::learner
