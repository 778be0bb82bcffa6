// Actors that fly quadrotors and hand their experience to an adder (Acme's Actor / Adder /
// VariableSource split, STYLE.md). Pure: no DDS here; the DDS adder and variable source live in
// the actor's process wiring, and tests use the in-process fakes below.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "l2f/environment.hpp"
#include "l2f/evaluation.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/rng.hpp"

namespace l2f::actor {

// Writes experience somewhere (a replay buffer in-process, the transitions topic over DDS).
class Adder {
 public:
  virtual ~Adder() = default;
  virtual void add(const learner::StepRecord& step) = 0;
  // Pushes out anything buffered (end of a batch, shutdown).
  virtual void flush() {}
};

// A deterministic policy and the version it carries (0: none yet).
struct VersionedPolicy {
  std::uint64_t version = 0;
  BatchPolicy act;
};

// Hands out the newest policy (Acme's VariableSource).
class VariableSource {
 public:
  virtual ~VariableSource() = default;
  // The newest policy, or nullptr while none has arrived.
  virtual std::shared_ptr<const VersionedPolicy> latest() = 0;
};

// In-process fakes for tests and the single-process trainer.
class VectorAdder final : public Adder {
 public:
  void add(const learner::StepRecord& step) override { steps.push_back(step); }
  std::vector<learner::StepRecord> steps;
};

class ReplayAdder final : public Adder {
 public:
  explicit ReplayAdder(learner::ReplayBuffer& replay) : replay_(replay) {}
  void add(const learner::StepRecord& step) override { rejected_ += replay_.add(step) ? 0 : 1; }
  std::uint64_t rejected() const { return rejected_; }

 private:
  learner::ReplayBuffer& replay_;
  std::uint64_t rejected_ = 0;
};

class FixedVariableSource final : public VariableSource {
 public:
  explicit FixedVariableSource(std::shared_ptr<const VersionedPolicy> policy = nullptr) : policy_(std::move(policy)) {}
  void set(std::shared_ptr<const VersionedPolicy> policy) { policy_ = std::move(policy); }
  std::shared_ptr<const VersionedPolicy> latest() override { return policy_; }

 private:
  std::shared_ptr<const VersionedPolicy> policy_;
};

struct ActorOptions {
  std::uint32_t actor_id = 0;
  int environments = 1;
  std::uint64_t seed = 0;
  // Gaussian exploration noise on the policy's action, clamped to [-1, 1] (FACTS section 4).
  float exploration_noise_std = 0.3f;
  // Id of every environment's first episode. The replay buffer needs episode ids that keep
  // rising per (actor, environment), also across a restart of the actor process, so the
  // process starts them from the clock (actor_episode_base()).
  std::uint64_t first_episode_id = 0;
};

// A first episode id above every id an earlier process with the same actor id used, as long as
// its environments finished fewer than one episode per 64 ns: the wall clock in units of 64 ns.
std::uint64_t actor_episode_base();

// Episode statistics since the last call to take_statistics().
struct ActorStatistics {
  std::uint64_t steps = 0;
  std::uint64_t episodes = 0;
  std::uint64_t episode_steps_sum = 0;
  std::uint64_t terminated = 0;
  std::uint64_t truncated = 0;
  double mean_episode_steps() const { return episodes ? static_cast<double>(episode_steps_sum) / episodes : 0.0; }
};

// Steps `environments` quadrotors in lockstep with one batched policy call per step.
// Every environment has its own random stream (Rng::derived(seed, env)), exploration noise
// another, so runs are reproducible for a given seed and actor id.
class QuadrotorActor {
 public:
  QuadrotorActor(const EnvironmentParameters<float>& parameters, const ActorOptions& options, Adder& adder);

  // Swaps in a policy; takes effect at the next step (never mid-step).
  void set_policy(std::shared_ptr<const VersionedPolicy> policy) { policy_ = std::move(policy); }
  std::uint64_t policy_version() const { return policy_ ? policy_->version : 0; }
  bool has_policy() const { return policy_ != nullptr; }

  // One step of every environment; finished episodes restart at once. Throws
  // std::logic_error without a policy.
  void step();

  ActorStatistics take_statistics();
  const ActorStatistics& total_statistics() const { return total_; }
  int environments() const { return static_cast<int>(envs_.size()); }
  const QuadrotorEnvironment<float>& environment(int i) const { return envs_[static_cast<std::size_t>(i)]; }

  // Everything needed to continue exactly (checkpoints of the single-process trainer).
  struct EnvironmentState {
    QuadrotorState<float> state;
    Disturbance<float> disturbance;
    std::vector<float> action_history;  // H x 4, oldest first
    std::uint32_t step_count = 0;
    std::uint64_t episode_id = 0;
    float initial_history_action = 0;
    std::vector<float> actor_observation;  // the noisy observation the next action will see
    Rng::State rng;
  };
  std::vector<EnvironmentState> save_state() const;
  void restore_state(const std::vector<EnvironmentState>& state, const Rng::State& exploration_rng);
  const Rng& exploration_rng() const { return exploration_rng_; }

 private:
  void start_episode(std::size_t i);

  ActorOptions options_;
  Adder& adder_;
  std::shared_ptr<const VersionedPolicy> policy_;
  std::vector<QuadrotorEnvironment<float>> envs_;
  std::vector<Rng> env_rngs_;
  std::vector<std::uint64_t> episode_ids_;
  std::vector<float> initial_history_action_;
  Rng exploration_rng_;
  Eigen::MatrixXf observations_;  // (obs x N) the noisy observation of each env's current state
  Eigen::MatrixXf actions_;       // (4 x N)
  ActorStatistics since_last_, total_;
};

}  // namespace l2f::actor
