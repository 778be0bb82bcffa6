// The l2f-actor process as one function: the actor loop over DDS (the learner's run
// configuration, its policy topic as the variable source, the transitions topic as the adder),
// heartbeats and metrics. The declaration is DDS-free; the implementation is
// actor/src/dds_process.cpp.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

namespace l2f::actor {

struct ActorProcessOptions {
  std::uint32_t actor_id = 0;
  int environments = 1;
  std::uint64_t seed = 0;
  unsigned domain_id = 0;
  // Stop after this many steps per environment (0: until stopped or the learner finishes).
  std::uint64_t max_steps = 0;
};

// Waits for the run configuration and the first policy, then steps until `stop`, max_steps or
// the end of the run; flushes what it collected. Returns the process exit status (0 also when
// stopped before the run began); throws on DDS failures.
int run_actor_process(const ActorProcessOptions& options, std::atomic<bool>& stop);

}  // namespace l2f::actor
