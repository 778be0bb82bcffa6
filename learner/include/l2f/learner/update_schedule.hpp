// When TD3 updates are owed: the one schedule of l2f-train and l2f-learner.
//
// FACTS.md section 4: one critic update every 10 environment steps once 15,000 are collected,
// one actor update every 20 once 30,000 are. Stated as updates owed after N inserted steps, the
// same rule serves one environment stepping in process (l2f-train: the updates owed after each
// step run before the next one) and any number of actors feeding a learner (l2f-learner: the
// sample-to-insert limiter of rate_limiter.hpp lets the learner run what is owed and holds the
// actors back when it falls behind). The paper's 1,000,000-step run owes 98,501 critic and
// 48,501 actor updates.
#pragma once

#include <cstdint>

#include "config.pb.h"

namespace l2f::learner {

// One kind of update: one is owed at every inserted-step count k with k >= max(warmup, 1) and
// k % interval == 0 (k counts steps from 1, so the step that completes k inserted steps owes it).
class IntervalSchedule {
 public:
  // Throws std::invalid_argument for interval 0.
  IntervalSchedule(std::uint64_t warmup_steps, std::uint64_t interval_steps);

  // Updates owed in total once `inserted` steps have been inserted.
  std::uint64_t due(std::uint64_t inserted) const {
    const std::uint64_t first = first_step();
    if (inserted < first) return 0;
    return inserted / interval_ - (first - 1) / interval_;
  }
  // The fewest inserted steps for which `updates` updates are owed (0 for none).
  std::uint64_t steps_covering(std::uint64_t updates) const {
    if (updates == 0) return 0;
    return ((first_step() + interval_ - 1) / interval_ + updates - 1) * interval_;
  }
  std::uint64_t warmup_steps() const { return warmup_; }
  std::uint64_t interval_steps() const { return interval_; }

 private:
  std::uint64_t first_step() const { return warmup_ > 0 ? warmup_ : 1; }
  std::uint64_t warmup_, interval_;
};

class UpdateSchedule {
 public:
  UpdateSchedule(IntervalSchedule critic, IntervalSchedule actor) : critic_(critic), actor_(actor) {}
  // td3.critic_warmup_steps / critic_update_interval_steps and the actor's.
  static UpdateSchedule from_config(const config::Td3Config& td3);

  std::uint64_t critic_updates_due(std::uint64_t inserted_steps) const { return critic_.due(inserted_steps); }
  std::uint64_t actor_updates_due(std::uint64_t inserted_steps) const { return actor_.due(inserted_steps); }
  // Whether every update owed for `inserted_steps` is done.
  bool caught_up(std::uint64_t inserted_steps, std::uint64_t critic_updates, std::uint64_t actor_updates) const {
    return critic_updates >= critic_updates_due(inserted_steps) && actor_updates >= actor_updates_due(inserted_steps);
  }
  // The environment step (inserted-step count) at which update `k` (from 0) falls due: the
  // learning-rate schedule is stated in environment steps.
  std::uint64_t critic_update_step(std::uint64_t k) const { return critic_.steps_covering(k + 1); }
  std::uint64_t actor_update_step(std::uint64_t k) const { return actor_.steps_covering(k + 1); }
  const IntervalSchedule& critic() const { return critic_; }
  const IntervalSchedule& actor() const { return actor_; }

 private:
  IntervalSchedule critic_, actor_;
};

}  // namespace l2f::learner
