// The single-process trainer of l2f-train, the paper's loop (FACTS.md section 4) built from the
// same parts as the service: the actor l2f-actor runs (one environment, exploration noise on the
// noisy actor observation), a replay adder into the buffer, and the TD3 updates the one update
// schedule says are owed after each step (run_owed_updates, as l2f-learner runs them). Learning
// curve, periodic checkpoints, policy snapshot, exact resume. No DDS.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "checkpoint.pb.h"
#include "config.pb.h"
#include "l2f/actor/actor.hpp"
#include "l2f/actor/evaluation.hpp"
#include "l2f/environment.hpp"
#include "l2f/learner/curve.hpp"
#include "l2f/learner/diagnostics.hpp"
#include "l2f/learner/replay_adder.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/learner/update_schedule.hpp"
#include "l2f/rng.hpp"
#include "policy.pb.h"

namespace l2f::learner {

struct TrainerOptions {
  config::RunConfig config;
  std::uint64_t seed = 0;
  // Update workers (threads of the data-parallel TD3 update); a resume keeps the stored count.
  int workers = 2;
  // Run identity written into snapshots; empty: derived from the seed and the start time.
  std::string run_id;
  // An actor update due in the same step as a critic update reuses the critic's minibatch
  // (Td3::update_actor_on_critic_batch); otherwise it samples its own.
  bool reuse_critic_batch = true;
  // The network that snapshots (policy.pb) and the final evaluation use: the Polyak-averaged
  // actor target (an average of the last few hundred actor iterates, steadier than the latest
  // one) or the online actor.
  bool deploy_actor_target = true;
};

class Trainer {
 public:
  // A fresh run (networks from the seed, empty replay buffer, first episode started).
  explicit Trainer(const TrainerOptions& options);
  // Resumes from a checkpoint of this trainer (config, seed and workers from the file; the
  // replay buffer is restored when the file has one). `workers` set: that many update threads
  // instead of the stored count (any count up to the run's minibatch shares, td3.update_shares,
  // continues bit for bit). Throws CheckpointError.
  static std::unique_ptr<Trainer> resume(const std::string& checkpoint_path,
                                         std::optional<int> workers = std::nullopt);
  ~Trainer();

  // One environment step of the actor and the updates owed after it.
  void step();
  // Steps until `total_steps` environment steps are done. Every `curve_interval` steps (the
  // step count a multiple of it) `on_curve` gets a record.
  void run_until(std::uint64_t total_steps, std::uint64_t curve_interval,
                 const std::function<void(const CurveRecord&)>& on_curve);

  // Closes the current curve interval: the record at this step with the episodes finished, the
  // step rate since the previous call, the networks' diagnostics (l2f/learner/diagnostics.hpp,
  // once the critics train) and the newest validation survival given to note_validation()
  // (l2f/learner/curve.hpp).
  CurveRecord take_curve_record();
  // The survival rate of a validation evaluation of the deployed policy at this step (l2f-train
  // --keep-best-every), for the curve records from here on.
  void note_validation(double survival_rate) { validation_survival_rate_ = survival_rate; }

  std::uint64_t steps() const { return steps_; }
  // The run identity its snapshots carry.
  const std::string& run_id() const { return run_id_; }
  std::uint64_t episodes_finished() const;
  const config::RunConfig& config() const { return config_; }
  const Td3& td3() const { return *td3_; }
  const ReplayBuffer& replay() const { return *replay_; }
  const QuadrotorEnvironment<float>& environment() const { return actor_->environment(0); }
  const actor::QuadrotorActor& actor() const { return *actor_; }
  // Training wall time so far, summed over resumes [s].
  double wall_s() const;

  // Everything that continues the run exactly (the replay buffer goes beside it in the file).
  checkpoint::CheckpointHeader checkpoint_header() const;
  void write_checkpoint(const std::string& path, bool include_replay) const;
  // The deployed actor (TrainerOptions::deploy_actor_target) as a snapshot; each call takes the
  // next policy version.
  policy::PolicySnapshot snapshot();
  // The deployed actor as a deterministic BatchPolicy (a copy: later training does not change it).
  BatchPolicy policy() const;
  const nn::Mlp<float>& deployed_actor() const;
  // The other one of the online actor and its Polyak-averaged target.
  const nn::Mlp<float>& other_actor() const;

 private:
  Trainer(const checkpoint::CheckpointHeader& header, const std::string& path, std::optional<int> workers);
  // The networks, buffer and actor of a run of `config_` and `seed_` (fresh ones).
  void build(int workers);

  // The actor acts with TD3's online actor as it is at each step (the paper's loop: no policy
  // lag in process).
  class OnlineActorSource final : public actor::VariableSource {
   public:
    explicit OnlineActorSource(Td3& td3);
    std::shared_ptr<const actor::VersionedPolicy> latest() override { return policy_; }

   private:
    std::shared_ptr<const actor::VersionedPolicy> policy_;
  };

  config::RunConfig config_;
  std::uint64_t seed_ = 0;
  std::string run_id_;
  EnvironmentParameters<float> parameters_;
  std::unique_ptr<Td3> td3_;
  std::unique_ptr<ReplayBuffer> replay_;
  std::unique_ptr<ReplayAdder> adder_;
  std::unique_ptr<OnlineActorSource> source_;
  std::unique_ptr<actor::QuadrotorActor> actor_;
  UpdateSchedule schedule_;
  std::unique_ptr<TrainingProbe> probe_;
  double validation_survival_rate_ = std::nan("");
  bool reuse_critic_batch_ = true;
  bool deploy_actor_target_ = true;

  std::uint64_t steps_ = 0;
  std::uint64_t policy_version_ = 0;
  // Where the previous curve record was taken (this process's run only: the rate of a resumed
  // run's first record starts at the resume).
  std::uint64_t record_step_ = 0;
  double record_wall_s_ = -1;
  double wall_before_s_ = 0;
  double started_at_s_ = 0;
};

// What l2f-train writes and when (the loop of learner/apps/l2f-train.cpp).
struct TrainOutputs {
  // DIR: policy.pb, checkpoint.pb, curve.jsonl, curve.csv, checkpoints/checkpoint-<step>.pb.
  std::string directory;
  std::uint64_t total_steps = 0;
  std::uint64_t curve_interval_steps = 10'000;
  // Periodic checkpoints every this many steps (0: only the final one), newest `kept` kept.
  std::uint64_t checkpoint_interval_steps = 0;
  std::uint32_t checkpoints_kept = 3;
  bool checkpoint_replay = true;
  bool durable_checkpoints = true;
  // Append to an existing curve.jsonl and curve.csv (a resumed run) instead of starting afresh.
  bool append_curve = false;
  // The progress line (l2f/learner/progress.hpp) on stderr: rewritten in place about twice a
  // second (a terminal), else a plain line every progress_interval_steps.
  bool progress_in_place = false;
  std::uint64_t progress_interval_steps = 100'000;
  // Polled between steps: when it returns true the run stops early, still writing the final
  // checkpoint and policy (SIGINT/SIGTERM in l2f-train). Null: never.
  std::function<bool()> stop_requested;
  // Every this many steps (0: never), between steps, `on_validation_point` gets the trainer
  // (l2f-train offers the deployed policy to the best-policy keeper there).
  std::uint64_t validation_interval_steps = 0;
  std::function<void(Trainer&)> on_validation_point;
  // Evaluate the final policy by FACTS section 9.
  bool evaluate = true;
  EvaluationOptions evaluation;
};

struct TrainResult {
  std::uint64_t steps = 0;
  // Training wall time (all runs of a resumed training) and this run's evaluation time [s].
  double wall_s = 0;
  double evaluation_wall_s = 0;
  std::optional<EvaluationResult> evaluation;
  // The same evaluation of the actor that is not deployed (the online actor when the target is
  // deployed, and the other way round), for comparing the two.
  std::optional<EvaluationResult> other_actor_evaluation;
};

// Runs `trainer` to outputs.total_steps, writing the curve, periodic and final checkpoints and
// the final policy snapshot, then evaluates. Throws on I/O failure (CheckpointError,
// std::runtime_error naming the file).
TrainResult train(Trainer& trainer, const TrainOutputs& outputs);

}  // namespace l2f::learner
