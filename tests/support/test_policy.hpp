// A small policy snapshot that verifies, for the environment of a run configuration: what the
// tests of policy followers (DdsPolicySource, the live evaluator) and of l2f-evaluator fly. Its
// network is random (seeded), so it survives nothing in particular; what matters is that it is
// a snapshot the learner could have sent.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "config.pb.h"
#include "l2f/config.hpp"
#include "l2f/environment.hpp"
#include "l2f/nn/mlp.hpp"
#include "l2f/policy.hpp"
#include "l2f/rng.hpp"

namespace l2f::test {

// `observation_size` 0: the one the run's environment gives (another size cannot fly there);
// `weights_seed` 0: the weights are drawn from `version`.
inline policy::PolicySnapshot small_snapshot(const config::RunConfig& config, const std::string& run_id,
                                             std::uint64_t version, std::uint64_t training_step,
                                             int observation_size = 0, std::uint64_t weights_seed = 0) {
  const int run_size = environment_parameters<float>(config.environment()).actor_observation_size();
  const int inputs = observation_size > 0 ? observation_size : run_size;
  nn::Mlp<float> actor(inputs, {{16, nn::Activation::kTanh}, {4, nn::Activation::kTanh}});
  Rng rng(weights_seed > 0 ? weights_seed : version);
  actor.initialize(rng);
  policy::SnapshotInfo info;
  info.run_id = run_id;
  info.policy_version = version;
  info.training_step = training_step;
  info.environment_hash = config::environment_hash(config.environment());
  info.action_history_length = static_cast<std::uint32_t>(config.environment().action_history_length());
  return policy::build_snapshot(actor, info);
}

// A seeded random actor of `layers` over the paper's actor observation, as a snapshot with `info`
// (what the exporters and readers are checked on).
inline policy::PolicySnapshot random_actor_snapshot(const std::vector<nn::LayerSpec>& layers, std::uint64_t seed,
                                                    const policy::SnapshotInfo& info) {
  nn::Mlp<float> actor(layout::kActorObservationSize, layers);
  Rng rng(seed);
  actor.initialize(rng);
  return policy::build_snapshot(actor, info);
}

// Every activation but tanh: relu, FAST_TANH and identity layers, the FAST_TANH layer's weights
// scaled up so that it meets |z| > 3 (its clamp) as well as its rational part; the test vector and
// checksum are those of the scaled network.
inline policy::PolicySnapshot mixed_activation_snapshot(std::uint64_t seed, const policy::SnapshotInfo& info) {
  auto s = random_actor_snapshot(
      {{32, nn::Activation::kRelu}, {24, nn::Activation::kFastTanh}, {4, nn::Activation::kIdentity}}, seed, info);
  for (auto& w : *s.mutable_layers(1)->mutable_weights()) w *= 8.0f;
  return policy::build_snapshot(policy::network_from_snapshot(s), info);
}

}  // namespace l2f::test
