// The evaluation protocol's rollouts (FACTS.md section 9) on the one environment loop: an actor
// (l2f/actor/actor.hpp) without adder and without exploration, one environment per episode,
// each flying a single episode from the protocol's starts, recorded by an observer and
// summarized by l2f/evaluation.hpp.
#pragma once

#include "config.pb.h"
#include "l2f/environment.hpp"
#include "l2f/evaluation.hpp"

namespace l2f {

// Runs the protocol of FACTS section 9 for the training environment `environment`
// (evaluation_parameters: its dynamics, disturbance and noise; the paper's starts without hover
// starts; box, velocity and angular-velocity limits only). All episodes run as one batch, in
// lockstep; finished episodes leave the batch. Episode i draws its start, disturbance and
// observation noise from Rng::derived(options.seed, i). Throws std::invalid_argument on options.episodes
// < 1 or a policy that returns the wrong shape.
EvaluationResult evaluate_policy(const config::EnvironmentConfig& environment, const BatchPolicy& policy,
                                 const EvaluationOptions& options = {});
// The parameters an episode of the protocol flies: `parameters` with the observation noise and
// the disturbances zeroed where `options` turns them off (the random streams draw them still).
EnvironmentParameters<float> flown_parameters(const EnvironmentParameters<float>& parameters,
                                              const EvaluationOptions& options);

// The same on explicit parameters (used as given: the caller decides starts and limits).
EvaluationResult evaluate_policy(const EnvironmentParameters<float>& parameters, const BatchPolicy& policy,
                                 const EvaluationOptions& options = {});

}  // namespace l2f
