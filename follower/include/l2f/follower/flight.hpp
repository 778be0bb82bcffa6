// The simulator as the follower's plant: l2f::step (common/include/l2f/quadrotor.hpp) at the
// control rate, a state estimate made from the simulated state, and the FACTS section 9
// evaluation flown by the follower at 500 Hz instead of the policy at 100 Hz.
#pragma once

#include "config.pb.h"
#include "l2f/environment.hpp"
#include "l2f/evaluation.hpp"
#include "l2f/follower/follower.hpp"
#include "l2f/rng.hpp"

namespace l2f::follower {

// What an estimator would report for `state`: the true state, and with `rng` the actor's
// observation noise of FACTS section 2 (standard deviations of `parameters`) on p, v and w, and
// the attitude turned by a small random rotation whose matrix elements move by about the
// orientation noise std (the follower builds R(q) itself, so the noise cannot sit on R).
StateEstimate estimate(const QuadrotorState<float>& state, const EnvironmentParameters<float>& parameters, Rng* rng);

// FACTS section 9 at the follower's control rate: the same episodes as evaluate_policy on
// `parameters` (episode i's start and disturbance from Rng::derived(options.seed, i) through
// QuadrotorEnvironment::reset(rng, true), then its estimate noise from the same stream), each
// as long in seconds (500 steps of 10 ms = 2500 ticks of 2 ms), stepped at dt = 1 /
// control_rate_hz, with termination checked every tick; positions are recorded once per
// history slot (every 10 ms), so the statistics are on the same grid as the 100 Hz figures.
// The history starts at 0 in every episode (FACTS section 2). Throws std::invalid_argument
// when `policy` does not pass the follower's gates.
EvaluationResult evaluate_follower(const EnvironmentParameters<float>& parameters, const PolicyDescription& policy,
                                   const EvaluationOptions& options, const FollowerOptions& follower_options = {});
EvaluationResult evaluate_follower(const config::EnvironmentConfig& environment, const PolicyDescription& policy,
                                   const EvaluationOptions& options, const FollowerOptions& follower_options = {});

}  // namespace l2f::follower
