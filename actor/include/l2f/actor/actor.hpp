// The one environment loop of l2f: actors that fly quadrotors, take their policy from a variable
// source and hand their experience to an adder (Acme's Actor / Adder / VariableSource split,
// STYLE.md). l2f-actor runs it with the DDS adder and policy source (dds_adapters.hpp), l2f-train
// with a replay adder and the learner's own actor in process (l2f/learner/trainer.hpp), and the
// evaluation protocol without adder and exploration (l2f/actor/evaluation.hpp), as Acme's
// evaluator is an actor without an adder. Pure: no DDS here; tests use the in-process fakes below.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "l2f/environment.hpp"
#include "l2f/evaluation.hpp"
#include "l2f/rng.hpp"
#include "l2f/step_record.hpp"

namespace l2f::actor {

// The motor command an environment flies for a policy output: clamped to [-1, 1], and motors
// off for a non-finite output (which would otherwise poison the replay or the flight).
inline float flown_action(float output) { return std::isfinite(output) ? std::clamp(output, -1.0f, 1.0f) : -1.0f; }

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
  // Environment steps of the run when the policy was taken (the snapshot's training_step; 0
  // when unknown): what an exploration-noise schedule follows in a service actor.
  std::uint64_t training_step = 0;
  BatchPolicy act;
};

// Hands out the newest policy (Acme's VariableSource).
class VariableSource {
 public:
  virtual ~VariableSource() = default;
  // The newest policy, or nullptr while none has arrived.
  virtual std::shared_ptr<const VersionedPolicy> latest() = 0;
};

// What the environments of an actor visit, step by step (the observers of Acme's environment
// loop): the evaluation protocol records positions and terminations through it.
class EnvironmentObserver {
 public:
  virtual ~EnvironmentObserver() = default;
  // Environment `env` took a step: `environment.state()` is where it went, `outcome` what came
  // of it. Called before a finished episode restarts.
  virtual void observe_step(int env, const QuadrotorEnvironment<float>& environment,
                            const StepOutcome<float>& outcome) = 0;
};

// In-process fakes for tests.
class VectorAdder final : public Adder {
 public:
  void add(const learner::StepRecord& step) override { steps.push_back(step); }
  std::vector<learner::StepRecord> steps;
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
  // Gaussian exploration noise on the policy's action, clamped to [-1, 1] (FACTS section 4). 0:
  // the policy's own actions, and no noise is drawn (evaluation).
  float exploration_noise_std = 0.3f;
  // The random streams (Rng::derived(seed, stream)) of each environment (starts, disturbances,
  // observation noise) and of the exploration noise. Empty: kDefaultExplorationStream and, per
  // environment, a stream keyed by (actor id, environment), so that actors with the same seed
  // never share one. The evaluation protocol and l2f-train name their own (FACTS section 9 starts;
  // the streams the trainer's recorded runs were made with).
  std::vector<std::uint64_t> environment_streams;
  std::uint64_t exploration_stream = kDefaultExplorationStream;
  static constexpr std::uint64_t kDefaultExplorationStream = 0xE7;
  // Episodes start from the evaluation protocol's starts (no hover starts, no dynamics
  // randomization: QuadrotorEnvironment::reset with evaluation = true).
  bool evaluation_starts = false;
  // Every environment flies one episode and then leaves the batch (evaluation): the actor is
  // done() once all have ended.
  bool single_episode = false;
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
  // The termination reasons counted apart (l2f::Termination without kNone, in its order).
  static constexpr int kTerminationReasonCount = static_cast<int>(kTerminationReasons.size());
  std::uint64_t steps = 0;
  std::uint64_t episodes = 0;
  std::uint64_t episode_steps_sum = 0;
  std::uint64_t terminated = 0;
  std::uint64_t truncated = 0;
  // Terminated episodes by reason: the box and the velocity limits or an error integral (which
  // a box-only evaluation, FACTS section 9, does not apply); they sum to `terminated`.
  std::array<std::uint64_t, kTerminationReasonCount> terminated_by{};
  static_assert(static_cast<int>(Termination::kOrientationErrorIntegral) == kTerminationReasonCount);
  double mean_episode_steps() const { return episodes ? static_cast<double>(episode_steps_sum) / episodes : 0.0; }
  std::uint64_t terminated_by_reason(Termination reason) const {
    return reason == Termination::kNone ? 0 : terminated_by[slot_of(reason)];
  }
  // Counts one episode terminated for `reason` (not kNone).
  void count_termination(Termination reason) {
    ++terminated;
    ++terminated_by[slot_of(reason)];
  }
  // Adds `other`'s counts to these.
  void add(const ActorStatistics& other);

 private:
  static std::size_t slot_of(Termination reason) { return static_cast<std::size_t>(reason) - 1; }
};

// Steps `environments` quadrotors in lockstep with one batched policy call per step. Every
// environment has its own random stream and the exploration noise another
// (ActorOptions::environment_streams), so runs are reproducible for a given seed and actor id.
class QuadrotorActor {
 public:
  // `adder` (may be null: nothing is stored), `source` (may be null: set_policy() only) and
  // `observer` (may be null) must outlive the actor.
  QuadrotorActor(const EnvironmentParameters<float>& parameters, const ActorOptions& options, Adder* adder,
                 VariableSource* source = nullptr, EnvironmentObserver* observer = nullptr);

  // Takes the variable source's newest policy (Acme's Actor::update); it acts from the next
  // step on, never mid-step. Returns true when the policy changed.
  bool update();
  // Swaps in a policy directly (as update() does with the source's).
  void set_policy(std::shared_ptr<const VersionedPolicy> policy) { policy_ = std::move(policy); }
  // Changes the exploration noise std of the next steps (a schedule, l2f/config.hpp). Whether noise is
  // drawn at all is fixed at construction (ActorOptions::exploration_noise_std != 0), so that an
  // evaluation actor never starts exploring and a schedule that reaches 0 keeps the stream's
  // draws in step with the steps.
  void set_exploration_noise_std(float std);
  std::uint64_t policy_version() const { return policy_ ? policy_->version : 0; }
  std::uint64_t policy_training_step() const { return policy_ ? policy_->training_step : 0; }
  float exploration_noise_std() const { return exploration_noise_std_; }
  bool has_policy() const { return policy_ != nullptr; }

  // One step of every environment still flying; finished episodes restart at once (or, with
  // ActorOptions::single_episode, leave the batch). Throws std::logic_error without a policy or
  // once done(), std::invalid_argument for a policy answering the wrong shape.
  void step();
  // ActorOptions::single_episode: every environment's episode has ended.
  bool done() const { return active_.empty(); }

  ActorStatistics take_statistics();
  // Statistics before the last take_statistics() call.
  const ActorStatistics& total_statistics() const { return total_; }
  std::uint64_t episodes_finished() const { return total_.episodes + since_last_.episodes; }
  int environments() const { return static_cast<int>(envs_.size()); }
  const QuadrotorEnvironment<float>& environment(int i) const { return envs_[static_cast<std::size_t>(i)]; }

  // Everything needed to continue exactly (checkpoints of the single-process trainer).
  struct EnvironmentState {
    QuadrotorState<float> state;
    Disturbance<float> disturbance;
    DynamicsSample<float> dynamics_sample;
    std::vector<float> action_history;  // H x 4, oldest first
    std::uint32_t step_count = 0;
    std::uint64_t episode_id = 0;
    float initial_history_action = 0;
    std::vector<float> actor_observation;  // the noisy observation the next action will see
    Rng::State rng;
  };
  struct State {
    std::vector<EnvironmentState> environments;
    Rng::State exploration_rng;
    // Statistics since the last take_statistics() and before it.
    ActorStatistics since_last, total;
  };
  // Throws std::logic_error with ActorOptions::single_episode (an evaluation is not resumed).
  State save_state() const;
  // Throws std::invalid_argument when `state` does not fit this actor's environments.
  void restore_state(const State& state);
  const Rng& exploration_rng() const { return exploration_rng_; }

 private:
  // The next episode of environment `env`, its noisy observation into `column`: from the sampler,
  // or, after an error-integral termination with continue_after_error_integral_termination, from
  // the state the flight reached (`ended_by`: why the last episode ended; kNone at the first).
  void start_episode(std::size_t env, Eigen::Index column, Termination ended_by = Termination::kNone);

  ActorOptions options_;
  Adder* adder_;
  VariableSource* source_;
  EnvironmentObserver* observer_;
  std::shared_ptr<const VersionedPolicy> policy_;
  std::vector<QuadrotorEnvironment<float>> envs_;
  std::vector<Rng> env_rngs_;
  std::vector<std::uint64_t> episode_ids_;
  std::vector<float> initial_history_action_;
  Rng exploration_rng_;
  float exploration_noise_std_;
  // The environments still flying, in column order of observations_ (all of them unless
  // single_episode).
  std::vector<std::size_t> active_;
  Eigen::MatrixXf observations_;  // (obs x active) the noisy observation of each env's current state
  Eigen::MatrixXf actions_;       // (4 x active)
  ActorStatistics since_last_, total_;
};

}  // namespace l2f::actor
