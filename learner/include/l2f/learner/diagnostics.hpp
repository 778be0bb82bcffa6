// What a run's networks believe, measured between updates, for finding out why a seed fails
// (the every-seed study, deploy/experiments/seed_study.sh). With the constant reward r = 1 and
// discount gamma, a state's value is the discounted number of steps the critic expects the
// policy to survive from it: (1 - gamma^T) / (1 - gamma), at most 1 / (1 - gamma) (100 for the
// paper's gamma 0.99, FACTS.md section 4) for a policy that never terminates (a truncation
// bootstraps). Reading the networks only, the probe changes nothing of the training.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "config.pb.h"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/nn/mlp.hpp"

namespace l2f::learner {

struct TrainingDiagnostics {
  // min(Q1, Q2)(s0, actor(s0)) of the online critics and actor over the probe's start states:
  // their mean and their lowest [discounted steps].
  double start_q_mean = 0;
  double start_q_min = 0;
  // Fraction of the online actor's action components at |a| >= kSaturatedAction on states drawn
  // from the replay buffer (the states the policy has flown): tanh outputs there pass almost no
  // gradient, and a saturated motor command is full or no throttle.
  double actor_saturation = 0;
};

class TrainingProbe {
 public:
  // |a| at or above this counts as saturated (tanh'(x) = 1 - a^2 < 0.02 there).
  static constexpr float kSaturatedAction = 0.99f;
  // Fixed, independent of the training seed, so that every run is probed at the same starts.
  static constexpr std::uint64_t kStartSeed = 0x5EED'57A7;

  // `starts` start states of the evaluation protocol (FACTS.md section 9: the paper's ranges,
  // no hover starts, a disturbance each) of this environment, noise-free observations with the
  // error integrals at zero; `replay_samples` replay states per measurement. Both >= 1
  // (std::invalid_argument otherwise).
  explicit TrainingProbe(const config::EnvironmentConfig& environment, int starts = 256, int replay_samples = 1024);

  // The diagnostics of td3's online networks now. The replay states are drawn with an RNG
  // derived from the buffer's accepted-step count, so a resumed run measures as the original
  // did; actor_saturation is NaN while the buffer has nothing to sample.
  TrainingDiagnostics measure(const Td3& td3, const ReplayBuffer& replay);

  int starts() const { return static_cast<int>(start_actor_observations_.cols()); }
  const Eigen::MatrixXf& start_actor_observations() const { return start_actor_observations_; }
  const Eigen::MatrixXf& start_critic_observations() const { return start_critic_observations_; }

 private:
  Eigen::MatrixXf start_actor_observations_, start_critic_observations_;
  int replay_samples_;
  Batch batch_;
  Eigen::MatrixXf critic_input_;
  nn::MlpWorkspace<float> actor_workspace_, critic_workspace_;
};

}  // namespace l2f::learner
