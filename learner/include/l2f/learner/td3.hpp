// TD3 with an asymmetric actor-critic (FACTS.md section 4): the actor sees the 146-value noisy
// actor observation, the twin critics see the 30-value privileged critic observation plus the
// action. Clipped double-Q targets with target-policy smoothing, a delayed actor, Polyak
// target networks. Pure: no I/O, every random number from explicit, checkpointable RNGs.
//
// Updates are data parallel over minibatch shares (td3.update_shares, at least one per worker
// thread): share s samples its part of the minibatch from the replay buffer with its own RNG and
// computes that part's gradients; the parts are summed in share order, so the result depends on
// the share count but never on how many threads ran the shares, which thread ran one, or when:
// one and two workers give the same bits by default, and a run resumes bit for bit with any
// worker count up to the share count. With one or two workers the critic update splits its work
// by critic instead: the shares sample and compute the targets, then each critic trains on the
// whole minibatch as one task (products twice as wide, no gradients handed between cores),
// summing its gradient share by share, so the bits are those of the data-parallel update.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "config.pb.h"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/update_schedule.hpp"
#include "l2f/nn/mlp.hpp"
#include "l2f/nn/optimizer.hpp"
#include "l2f/nn/parallel.hpp"
#include "l2f/rng.hpp"

namespace l2f::learner {

struct CriticUpdateStats {
  // Mean squared TD error of each critic on the minibatch, before the update.
  std::array<double, 2> loss{};
  // Mean target y over the minibatch.
  double mean_target = 0;
};

struct ActorUpdateStats {
  // -mean Q1(s, actor(s)) on the minibatch, before the update (-mean (Q1 + Q2) / 2 with
  // td3.actor_objective_mean_of_critics).
  double loss = 0;
};

class Td3 {
 public:
  using Matrix = Eigen::MatrixXf;
  using RowVector = Eigen::RowVectorXf;

  // Actor actor_observation_size -> hidden -> 4 (tanh output), critics critic_observation_size
  // + 4 -> hidden -> 1 (linear output), sizes and activations from `td3`; networks initialized
  // from `seed` (targets are copies), share RNGs derived from it. workers >= 1 threads (the
  // caller is one of them) run max(td3.update_shares, workers) shares; throws
  // std::invalid_argument when that is more than td3.batch_size.
  Td3(const config::Td3Config& td3, int actor_observation_size, int critic_observation_size, std::uint64_t seed,
      int workers = 2);
  ~Td3();
  Td3(const Td3&) = delete;
  Td3& operator=(const Td3&) = delete;

  // One critic update: each share samples its part of batch_size transitions, then both
  // critics take an Adam step on the clipped double-Q loss and their targets a Polyak step.
  CriticUpdateStats update_critic(const ReplayBuffer& replay);
  // One actor update on a fresh minibatch: Adam step on -Q1(s, actor(s)) (or on the critics'
  // mean, td3.actor_objective_mean_of_critics), Polyak step of the actor target.
  ActorUpdateStats update_actor(const ReplayBuffer& replay);
  // false with td3.independent_minibatches: the actor then samples its own (update_actor).
  bool actor_may_reuse_critic_batch() const { return !config_.independent_minibatches(); }
  // The same on the minibatch of the latest critic update, as Fujimoto et al.'s TD3 does when
  // the delayed actor update follows a critic update: saves one minibatch gather (a third of
  // the sampling). Throws std::logic_error before the first critic update.
  ActorUpdateStats update_actor_on_critic_batch();

  // The TD targets y = r + gamma (1 - terminated) min(Q1', Q2')(s', a') of a batch, with
  // a' = clamp(actor_target(s') + clip(noise, +-noise_clip), -1, 1) and `noise` the raw
  // (4 x batch) target-policy noise (FACTS section 4). A terminated row bootstraps nothing; a
  // truncated row bootstraps like any other. Exposed for tests; uses share 0's buffers.
  void critic_targets(const Batch& batch, const Matrix& noise, RowVector& targets);

  // Deterministic action of the actor for one observation (no exploration noise).
  void act(const float* actor_observation, float* action);
  // The same for a batch (actor_observation_size x N observations, 4 x N actions): the shape of
  // l2f::BatchPolicy, for an actor acting with the online network in process.
  void act(const Matrix& actor_observations, Matrix& actions);

  const config::Td3Config& config() const { return config_; }
  int actor_observation_size() const { return actor_.input_size(); }
  int critic_observation_size() const { return critic_observation_size_; }
  // Update threads, the caller included.
  int workers() const { return team_.size(); }
  // Minibatch shares (what the bits depend on).
  int shares() const { return share_count_; }

  nn::Mlp<float>& actor() { return actor_; }
  nn::Mlp<float>& actor_target() { return actor_target_; }
  nn::Mlp<float>& critic(int i) { return critics_[static_cast<std::size_t>(i)]; }
  nn::Mlp<float>& critic_target(int i) { return critic_targets_[static_cast<std::size_t>(i)]; }
  const nn::Mlp<float>& actor() const { return actor_; }
  const nn::Mlp<float>& actor_target() const { return actor_target_; }
  const nn::Mlp<float>& critic(int i) const { return critics_[static_cast<std::size_t>(i)]; }
  const nn::Mlp<float>& critic_target(int i) const { return critic_targets_[static_cast<std::size_t>(i)]; }
  nn::Adam<float>& actor_optimizer() { return actor_optimizer_; }
  nn::Adam<float>& critic_optimizer(int i) { return critic_optimizers_[static_cast<std::size_t>(i)]; }
  const nn::Adam<float>& actor_optimizer() const { return actor_optimizer_; }
  const nn::Adam<float>& critic_optimizer(int i) const { return critic_optimizers_[static_cast<std::size_t>(i)]; }
  // Share s's RNG: minibatch sampling and target-policy noise of its part.
  Rng& share_rng(int s);
  const Rng& share_rng(int s) const;

  // Runs the critic update data parallel whatever the worker count (tests compare it with the
  // split by critic, which one or two workers use by default; the bits are the same).
  void set_data_parallel_critic_update(bool data_parallel) { data_parallel_critic_update_ = data_parallel; }

  // Statistics of the most recent updates (zero before the first).
  const CriticUpdateStats& last_critic_stats() const { return last_critic_stats_; }
  const ActorUpdateStats& last_actor_stats() const { return last_actor_stats_; }
  std::uint64_t critic_updates() const { return critic_updates_; }
  std::uint64_t actor_updates() const { return actor_updates_; }
  // For checkpoint restore.
  void set_update_counts(std::uint64_t critic_updates, std::uint64_t actor_updates);

 private:
  struct Share;
  // Minibatch columns of share s (batch_size split as evenly as possible).
  Eigen::Index share(int s) const;
  // Thread t's range {begin, count} of a parameter vector, for the element-wise optimizer steps.
  std::pair<Eigen::Index, Eigen::Index> parameter_range(Eigen::Index parameters, int t) const;
  // Share s: targets of its batch into share.targets (noise already in share.noise).
  void compute_targets(Share& share, const Batch& batch);
  // A share's minibatch draw of `share_columns` columns from `replay`: its recent columns
  // (td3.recent_sample_fraction of them, rounded) first, then the uniform ones.
  void sample_share(Share& share, const ReplayBuffer& replay, Eigen::Index share_columns) const;
  // A share's part of a critic minibatch: sample, target-policy noise, targets y; adds their
  // sum to share.target_sum.
  void sample_with_targets(Share& share, const ReplayBuffer& replay, Eigen::Index share_columns);
  // Actor gradient of every share on its current batch, then the Adam and Polyak steps.
  ActorUpdateStats actor_step(const ReplayBuffer* replay);
  // The critic update for one or two workers (a task per critic) and for more (data parallel),
  // the same arithmetic; update_critic() picks one and keeps the statistics.
  void critic_step_by_critic(const ReplayBuffer& replay);
  void critic_step_data_parallel(const ReplayBuffer& replay);
  // First minibatch column of share s.
  Eigen::Index share_offset(int s) const;

  config::Td3Config config_;
  // The environment step each update falls due at, for the learning-rate schedule.
  UpdateSchedule schedule_;
  int critic_observation_size_;
  nn::Mlp<float> actor_, actor_target_;
  std::array<nn::Mlp<float>, 2> critics_, critic_targets_;
  nn::Adam<float> actor_optimizer_;
  std::array<nn::Adam<float>, 2> critic_optimizers_;
  std::vector<std::unique_ptr<Share>> shares_;
  // Before team_: checked before the team starts its threads.
  int share_count_;
  nn::WorkerTeam team_;
  nn::MlpWorkspace<float> act_workspace_;
  // critic_step_by_critic's whole minibatch per critic: [critic observation; action] and targets
  // (critic 1 reads critic 0's unless td3.independent_minibatches), its passes and gradient.
  std::array<Matrix, 2> whole_critic_input_;
  std::array<RowVector, 2> whole_targets_, whole_value_gradient_, whole_share_error_;
  std::array<nn::MlpWorkspace<float>, 2> whole_critic_workspace_;
  std::array<Eigen::VectorXf, 2> whole_critic_gradient_;
  std::vector<Eigen::Index> share_columns_;
  bool data_parallel_critic_update_ = false;
  std::uint64_t critic_updates_ = 0, actor_updates_ = 0;
  CriticUpdateStats last_critic_stats_;
  ActorUpdateStats last_actor_stats_;
};

// What one round of owed updates did.
struct UpdateRound {
  bool critic = false, actor = false;
  CriticUpdateStats critic_stats;
  ActorUpdateStats actor_stats;
  bool any() const { return critic || actor; }
};

// One round of the updates `schedule` owes for `inserted_steps`, the way both learners run them
// (l2f-train after every environment step, l2f-learner between ingests): one critic update when
// one is owed, then one actor update when one is owed, so the actor learns from the updated
// critic. The actor update reuses the critic update's minibatch when the critic just updated and
// `reuse_critic_batch` and the config allow it (Fujimoto et al.'s TD3: the delayed actor update
// follows a critic update on its batch); otherwise it samples its own. Nothing while the buffer
// cannot be sampled.
UpdateRound run_owed_updates(Td3& td3, const ReplayBuffer& replay, const UpdateSchedule& schedule,
                             std::uint64_t inserted_steps, bool reuse_critic_batch = true);
// Rounds of run_owed_updates until nothing is owed (l2f-train after each environment step);
// returns the rounds run.
int run_all_owed_updates(Td3& td3, const ReplayBuffer& replay, const UpdateSchedule& schedule,
                         std::uint64_t inserted_steps, bool reuse_critic_batch = true);

// The learning rate of an update due at environment step `step` (td3.final_learning_rate_fraction
// and the decay steps; td3.learning_rate throughout by default).
double scheduled_learning_rate(const config::Td3Config& td3, std::uint64_t step);

// The target-policy noise std of a critic update due at environment step `step`
// (td3.final_target_policy_noise_fraction and its decay steps; td3.target_policy_noise_std
// throughout by default).
double scheduled_target_policy_noise_std(const config::Td3Config& td3, std::uint64_t step);

// The actor architecture of a config: input -> hidden x hidden_layers -> 4, tanh output.
nn::Mlp<float> make_actor(const config::Td3Config& td3, int actor_observation_size);
// The critic architecture: critic observation + 4 -> hidden x hidden_layers -> 1, linear output.
nn::Mlp<float> make_critic(const config::Td3Config& td3, int critic_observation_size);

}  // namespace l2f::learner
