// Test data shared by the learner tests: replay buffers of synthetic episodes.
#pragma once

#include <cstddef>
#include <cstdint>

#include "file_bytes.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/rng.hpp"

namespace l2f::test {

enum class EpisodeEnd { kTerminated, kTruncated };

// Appends `steps` steps of episodes `episode_length` steps long (values uniform in [-1, 1],
// each episode's last step terminated or truncated, its next state explicit); returns how many
// the buffer accepted. A later call continues the stream with first_episode above the last one.
inline std::size_t add_synthetic_episodes(learner::ReplayBuffer& replay, std::size_t steps, std::uint32_t episode_length,
                                          EpisodeEnd end, Rng& rng, std::uint64_t first_episode = 0) {
  learner::StepRecord r;
  std::uint64_t episode = first_episode;
  std::uint32_t t = 0;
  std::size_t accepted = 0;
  for (std::size_t i = 0; i < steps; ++i) {
    r.episode_id = episode;
    r.step_in_episode = t;
    for (auto& v : r.actor_state) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : r.critic_observation) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : r.action) v = static_cast<float>(rng.uniform(-1, 1));
    const bool last = ++t == episode_length;
    r.terminated = last && end == EpisodeEnd::kTerminated;
    r.truncated = last && end == EpisodeEnd::kTruncated;
    r.next_actor_state = r.actor_state;
    r.next_critic_observation = r.critic_observation;
    accepted += replay.add(r);
    if (last) {
      ++episode;
      t = 0;
    }
  }
  return accepted;
}

}  // namespace l2f::test
