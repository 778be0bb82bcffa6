// The in-process adder of l2f-train: an actor's steps go straight into the replay buffer (over DDS
// they go to the learner's buffer through the transitions topic instead, dds_adapters.hpp).
#pragma once

#include <cstdint>

#include "l2f/actor/actor.hpp"
#include "l2f/learner/replay_buffer.hpp"

namespace l2f::learner {

class ReplayAdder final : public actor::Adder {
 public:
  explicit ReplayAdder(ReplayBuffer& replay) : replay_(replay) {}
  // A step the buffer refuses (a non-finite state of a diverged episode, which ends the episode)
  // is counted by the buffer by reason, and here.
  void add(const StepRecord& step) override { rejected_ += replay_.add(step) ? 0 : 1; }
  std::uint64_t rejected() const { return rejected_; }

 private:
  ReplayBuffer& replay_;
  std::uint64_t rejected_ = 0;
};

}  // namespace l2f::learner
