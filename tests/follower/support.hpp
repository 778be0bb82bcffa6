// Policies for the follower tests: real snapshots of random actor networks (policy::build_snapshot,
// as the learner publishes them) converted to the follower's plain struct.
#pragma once

#include <string>

#include "l2f/follower/snapshot.hpp"
#include "l2f/nn/mlp.hpp"
#include "l2f/policy.hpp"
#include "l2f/rng.hpp"

namespace l2f::follower::testing {

// The paper's actor (146 -> 64 -> 64 -> 4, tanh) with weights drawn from `seed`.
inline policy::PolicySnapshot paper_snapshot(std::uint64_t seed, std::uint64_t version = 1,
                                             const std::string& run = "run-a",
                                             nn::Activation hidden = nn::Activation::kTanh) {
  nn::Mlp<float> actor(146, {{64, hidden}, {64, hidden}, {4, nn::Activation::kTanh}});
  Rng rng(seed);
  actor.initialize(rng);
  policy::SnapshotInfo info;
  info.run_id = run;
  info.policy_version = version;
  info.training_step = 1000 * version;
  info.environment_hash = 42;
  info.hover_throttle = 0.3288;
  return policy::build_snapshot(actor, info);
}

inline PolicyDescription paper_policy(std::uint64_t seed, std::uint64_t version = 1,
                                      const std::string& run = "run-a") {
  return from_snapshot(paper_snapshot(seed, version, run));
}

// The checksum brought up to date after a test changed the network on purpose.
inline PolicyDescription resealed(PolicyDescription p) {
  p.checksum_crc32 = compute_checksum(p);
  return p;
}

}  // namespace l2f::follower::testing
