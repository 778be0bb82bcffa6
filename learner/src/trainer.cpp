// The single-process trainer (learner/include/l2f/learner/trainer.hpp).
#include "l2f/learner/trainer.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "l2f/config.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/progress.hpp"
#include "l2f/nn/mlp.hpp"
#include "l2f/policy.hpp"

namespace l2f::learner {
namespace {

// Streams of the trainer's RNGs, apart from Td3's (0 for initialization, 1 + w for workers).
constexpr std::uint64_t kEnvironmentStream = 100;
constexpr std::uint64_t kExplorationStream = 101;

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string default_run_id(std::uint64_t seed) {
  const auto since_epoch = std::chrono::system_clock::now().time_since_epoch();
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(since_epoch).count();
  char text[64];
  std::snprintf(text, sizeof text, "l2f-train-s%llu-%llx-%d", static_cast<unsigned long long>(seed),
                static_cast<unsigned long long>(ms), static_cast<int>(::getpid()));
  return text;
}

template <typename Repeated, typename It>
void assign_floats(Repeated* out, It begin, It end) {
  out->Clear();
  for (It i = begin; i != end; ++i) out->Add(*i);
}

}  // namespace

Trainer::OnlineActorSource::OnlineActorSource(Td3& td3) {
  auto policy = std::make_shared<actor::VersionedPolicy>();
  policy->version = 1;
  policy->act = [&td3](const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions) { td3.act(observations, actions); };
  policy_ = std::move(policy);
}

void Trainer::build(int workers) {
  td3_ = std::make_unique<Td3>(config_.td3(), parameters_.actor_observation_size(), layout::kCriticObservationSize,
                               seed_, workers);
  replay_ = std::make_unique<ReplayBuffer>(config_.td3().replay_capacity(), parameters_.action_history_length);
  adder_ = std::make_unique<ReplayAdder>(*replay_);
  source_ = std::make_unique<OnlineActorSource>(*td3_);
  actor::ActorOptions options;
  options.seed = seed_;
  options.exploration_noise_std = static_cast<float>(config_.td3().exploration_noise_std());
  options.environment_streams = {kEnvironmentStream};
  options.exploration_stream = kExplorationStream;
  actor_ = std::make_unique<actor::QuadrotorActor>(parameters_, options, adder_.get(), source_.get());
  actor_->update();
  probe_ = std::make_unique<TrainingProbe>(config_.environment());
}

Trainer::Trainer(const TrainerOptions& options)
    : config_(options.config),
      seed_(options.seed),
      run_id_(options.run_id.empty() ? default_run_id(options.seed) : options.run_id),
      parameters_(environment_parameters<float>(options.config.environment())),
      schedule_(UpdateSchedule::from_config(options.config.td3())),
      reuse_critic_batch_(options.reuse_critic_batch),
      deploy_actor_target_(options.deploy_actor_target) {
  config::validate(config_);
  build(options.workers);
  started_at_s_ = now_s();
  record_step_ = steps_;
  record_wall_s_ = wall_s();
}

namespace {

// The episode statistics of a checkpoint, checked: the reasons' counts (absent before they were
// counted) must sum to the terminations, without wrapping around. Throws CheckpointError.
actor::ActorStatistics restore_statistics(const checkpoint::ActorStatisticsState& s, const std::string& path) {
  actor::ActorStatistics out;
  out.steps = s.steps();
  out.episodes = s.episodes();
  out.episode_steps_sum = s.episode_steps_sum();
  out.terminated = s.terminated();
  out.truncated = s.truncated();
  const int reasons = s.terminated_by_reason_size();
  if (reasons == 0) return out;
  if (reasons != actor::ActorStatistics::kTerminationReasonCount)
    throw CheckpointError("checkpoint " + path + ": the trainer's episode statistics count " + std::to_string(reasons) +
                          " termination reasons, expected " +
                          std::to_string(actor::ActorStatistics::kTerminationReasonCount));
  const auto refuse = [&](const std::string& by_reason) {
    throw CheckpointError("checkpoint " + path + ": the trainer's episode statistics count " + by_reason +
                          " terminations by reason and " + std::to_string(out.terminated) + " in all");
  };
  // The sum never passes the terminations (a count that would make it is refused first), so
  // neither it nor the subtraction can wrap around.
  std::uint64_t sum = 0;
  for (int i = 0; i < reasons; ++i) {
    const std::uint64_t count = s.terminated_by_reason(i);
    if (count > out.terminated - sum) refuse("more than " + std::to_string(out.terminated));
    out.terminated_by[static_cast<std::size_t>(i)] = count;
    sum += count;
  }
  if (sum != out.terminated) refuse(std::to_string(sum));
  return out;
}

void save_statistics(const actor::ActorStatistics& s, checkpoint::ActorStatisticsState* out) {
  out->set_steps(s.steps);
  out->set_episodes(s.episodes);
  out->set_episode_steps_sum(s.episode_steps_sum);
  out->set_terminated(s.terminated);
  out->set_truncated(s.truncated);
  out->clear_terminated_by_reason();
  for (const std::uint64_t count : s.terminated_by) out->add_terminated_by_reason(count);
}

template <typename Repeated>
bool all_finite(const Repeated& values) {
  return std::all_of(values.begin(), values.end(), [](float v) { return std::isfinite(v); });
}

// The actor's environment state of a checkpoint, checked: sizes, finite values, positive
// dynamics factors and an episode below its step limit. Throws CheckpointError naming the field.
actor::QuadrotorActor::EnvironmentState restore_environment(const checkpoint::ActorEnvironmentState& e,
                                                            const EnvironmentParameters<float>& parameters,
                                                            const std::string& path) {
  const auto fail = [&path](const std::string& what) {
    return CheckpointError("checkpoint " + path + ": the trainer's environment state " + what);
  };
  const auto history_values = static_cast<int>(layout::kActionSize) * parameters.action_history_length;
  if (e.state_size() != static_cast<int>(QuadrotorState<float>::kSize)) throw fail("has a malformed state");
  if (e.disturbance_size() != 6) throw fail("has a malformed disturbance");
  if (e.action_history_size() != history_values) throw fail("has a malformed action history");
  if (e.actor_observation_size() != parameters.actor_observation_size())
    throw fail("has a malformed actor observation");
  if (e.dynamics_sample_size() != 0 && e.dynamics_sample_size() != DynamicsSample<float>::kSize)
    throw fail("has a malformed dynamics sample");
  if (!all_finite(e.state()) || !all_finite(e.disturbance()) || !all_finite(e.action_history()) ||
      !all_finite(e.actor_observation()) || !std::isfinite(e.initial_history_action()))
    throw fail("holds a non-finite value");
  if (e.step_count() >= parameters.termination.episode_step_limit) throw fail("is past the episode step limit");
  actor::QuadrotorActor::EnvironmentState s;
  std::copy(e.state().begin(), e.state().end(), s.state.data());
  std::copy(e.disturbance().begin(), e.disturbance().begin() + 3, s.disturbance.force_n.begin());
  std::copy(e.disturbance().begin() + 3, e.disturbance().end(), s.disturbance.torque_nm.begin());
  if (e.dynamics_sample_size() != 0) {
    std::array<float, DynamicsSample<float>::kSize> factors;
    std::copy(e.dynamics_sample().begin(), e.dynamics_sample().end(), factors.begin());
    for (float f : factors)
      if (!(f > 0) || !std::isfinite(f)) throw fail("has a non-positive dynamics factor");
    s.dynamics_sample = DynamicsSample<float>::from_array(factors);
  }
  s.action_history.assign(e.action_history().begin(), e.action_history().end());
  s.step_count = e.step_count();
  s.episode_id = e.episode_id();
  s.initial_history_action = e.initial_history_action();
  s.actor_observation.assign(e.actor_observation().begin(), e.actor_observation().end());
  s.rng = restore_rng(e.rng());
  return s;
}

}  // namespace

Trainer::Trainer(const checkpoint::CheckpointHeader& header, const std::string& path, std::optional<int> workers)
    : config_(header.config()),
      seed_(header.trainer().seed()),
      run_id_(header.trainer().run_id()),
      parameters_(environment_parameters<float>(header.config().environment())),
      schedule_(UpdateSchedule::from_config(header.config().td3())) {
  if (!header.has_trainer()) throw CheckpointError("checkpoint " + path + " holds no single-process trainer state");
  try {
    config::validate(config_);
  } catch (const std::exception& e) {
    throw CheckpointError("checkpoint " + path + " has an invalid config: " + e.what());
  }
  const auto& t = header.trainer();
  reuse_critic_batch_ = t.reuse_critic_batch();
  deploy_actor_target_ = t.deploy_actor_target();
  build(resume_workers(workers, t.workers(), path));
  restore_td3(header.td3(), *td3_);
  if (t.environments_size() != actor_->environments())
    throw CheckpointError("checkpoint " + path + " holds " + std::to_string(t.environments_size()) +
                          " trainer environments, expected " + std::to_string(actor_->environments()));
  actor::QuadrotorActor::State state;
  for (const auto& e : t.environments()) state.environments.push_back(restore_environment(e, parameters_, path));
  state.exploration_rng = restore_rng(t.exploration_rng());
  state.since_last = restore_statistics(t.statistics_since_record(), path);
  state.total = restore_statistics(t.statistics_total(), path);
  actor_->restore_state(state);
  steps_ = t.environment_steps();
  policy_version_ = t.policy_version();
  wall_before_s_ = t.wall_s();
  started_at_s_ = now_s();
  record_step_ = steps_;
  record_wall_s_ = wall_s();
}

Trainer::~Trainer() = default;

std::unique_ptr<Trainer> Trainer::resume(const std::string& checkpoint_path, std::optional<int> workers) {
  std::unique_ptr<Trainer> trainer;
  read_checkpoint(checkpoint_path, [&](const checkpoint::CheckpointHeader& header) -> ReplayBuffer* {
    trainer.reset(new Trainer(header, checkpoint_path, workers));
    return header.has_replay() ? trainer->replay_.get() : nullptr;
  });
  return trainer;
}

double Trainer::wall_s() const { return wall_before_s_ + (now_s() - started_at_s_); }

std::uint64_t Trainer::episodes_finished() const { return actor_->episodes_finished(); }

void Trainer::step() {
  actor_->update();
  actor_->set_exploration_noise_std(static_cast<float>(config::scheduled_exploration_noise_std(config_.td3(), steps_)));
  actor_->step();
  ++steps_;
  run_all_owed_updates(*td3_, *replay_, schedule_, steps_, reuse_critic_batch_);
}

CurveRecord Trainer::take_curve_record() {
  CurveRecord r;
  r.step = steps_;
  r.wall_s = wall_s();
  const actor::ActorStatistics episodes = actor_->take_statistics();
  r.episodes = episodes.episodes;
  if (episodes.episodes > 0) r.mean_episode_steps = episodes.mean_episode_steps();
  const auto ended_by = [&episodes](Termination reason) {
    return static_cast<double>(episodes.terminated_by_reason(reason));
  };
  r.episodes_terminated_position = ended_by(Termination::kPosition);
  r.episodes_terminated_linear_velocity = ended_by(Termination::kLinearVelocity);
  r.episodes_terminated_angular_velocity = ended_by(Termination::kAngularVelocity);
  r.episodes_terminated_position_error_integral = ended_by(Termination::kPositionErrorIntegral);
  r.episodes_terminated_orientation_error_integral = ended_by(Termination::kOrientationErrorIntegral);
  r.episodes_truncated = static_cast<double>(episodes.truncated);
  r.critic_updates = td3_->critic_updates();
  r.actor_updates = td3_->actor_updates();
  if (r.critic_updates > 0) {
    const auto& c = td3_->last_critic_stats();
    r.critic_loss = 0.5 * (c.loss[0] + c.loss[1]);
  }
  if (r.actor_updates > 0) r.actor_loss = td3_->last_actor_stats().loss;
  if (r.critic_updates > 0) {
    r.mean_target_q = td3_->last_critic_stats().mean_target;
    const TrainingDiagnostics d = probe_->measure(*td3_, *replay_);
    r.start_q_mean = d.start_q_mean;
    r.start_q_min = d.start_q_min;
    r.actor_saturation = d.actor_saturation;
  }
  r.validation_survival_rate = validation_survival_rate_;
  if (record_wall_s_ >= 0 && r.wall_s > record_wall_s_)
    r.transitions_per_s = static_cast<double>(steps_ - record_step_) / (r.wall_s - record_wall_s_);
  record_step_ = steps_;
  record_wall_s_ = r.wall_s;
  return r;
}

void Trainer::run_until(std::uint64_t total_steps, std::uint64_t curve_interval,
                        const std::function<void(const CurveRecord&)>& on_curve) {
  while (steps_ < total_steps) {
    step();
    if (curve_interval > 0 && steps_ % curve_interval == 0) {
      const CurveRecord record = take_curve_record();
      if (on_curve) on_curve(record);
    }
  }
}

checkpoint::CheckpointHeader Trainer::checkpoint_header() const {
  checkpoint::CheckpointHeader h;
  *h.mutable_config() = config_;
  save_td3(*td3_, h.mutable_td3());
  auto* t = h.mutable_trainer();
  t->set_seed(seed_);
  t->set_run_id(run_id_);
  t->set_environment_steps(steps_);
  t->set_workers(static_cast<std::uint32_t>(td3_->workers()));
  t->set_policy_version(policy_version_);
  t->set_wall_s(wall_s());
  t->set_reuse_critic_batch(reuse_critic_batch_);
  t->set_deploy_actor_target(deploy_actor_target_);
  const auto state = actor_->save_state();
  for (const auto& s : state.environments) {
    auto* e = t->add_environments();
    assign_floats(e->mutable_state(), s.state.data(), s.state.data() + QuadrotorState<float>::kSize);
    assign_floats(e->mutable_disturbance(), s.disturbance.force_n.begin(), s.disturbance.force_n.end());
    for (float v : s.disturbance.torque_nm) e->add_disturbance(v);
    if (parameters_.randomization.enabled()) {
      const auto factors = s.dynamics_sample.as_array();
      assign_floats(e->mutable_dynamics_sample(), factors.begin(), factors.end());
    }
    assign_floats(e->mutable_action_history(), s.action_history.begin(), s.action_history.end());
    e->set_step_count(s.step_count);
    e->set_episode_id(s.episode_id);
    e->set_initial_history_action(s.initial_history_action);
    assign_floats(e->mutable_actor_observation(), s.actor_observation.begin(), s.actor_observation.end());
    save_rng(s.rng, e->mutable_rng());
  }
  save_rng(state.exploration_rng, t->mutable_exploration_rng());
  save_statistics(state.since_last, t->mutable_statistics_since_record());
  save_statistics(state.total, t->mutable_statistics_total());
  return h;
}

void Trainer::write_checkpoint(const std::string& path, bool include_replay) const {
  learner::write_checkpoint(path, checkpoint_header(), include_replay ? replay_.get() : nullptr);
}

policy::PolicySnapshot Trainer::snapshot() {
  policy::SnapshotInfo info;
  info.run_id = run_id_;
  info.policy_version = ++policy_version_;
  info.training_step = steps_;
  info.environment_hash = config::environment_hash(config_.environment());
  info.hover_throttle = static_cast<double>(parameters_.dynamics.hover_throttle());
  info.action_history_length = static_cast<std::uint32_t>(parameters_.action_history_length);
  return policy::build_snapshot(deployed_actor(), info);
}

const nn::Mlp<float>& Trainer::deployed_actor() const {
  return deploy_actor_target_ ? td3_->actor_target() : td3_->actor();
}

const nn::Mlp<float>& Trainer::other_actor() const {
  return deploy_actor_target_ ? td3_->actor() : td3_->actor_target();
}

BatchPolicy Trainer::policy() const { return nn::MlpFunction(deployed_actor()); }

TrainResult train(Trainer& trainer, const TrainOutputs& out) {
  namespace fs = std::filesystem;
  fs::create_directories(out.directory);
  const fs::path dir(out.directory);
  CurveWriter curve(out.directory, out.append_curve);
  ProgressPrinter progress_printer(stderr, out.progress_in_place, 0);
  const CheckpointWriteOptions write_options{out.durable_checkpoints};

  // The rate shown is this process's (a resumed run's earlier wall time is in elapsed only).
  const double start_wall = trainer.wall_s();
  const std::uint64_t start_step = trainer.steps();
  double last_progress_s = now_s();
  const auto progress_of = [&](const Trainer& t) {
    Progress p;
    p.step = t.steps();
    p.total_steps = out.total_steps;
    p.elapsed_s = t.wall_s();
    if (p.elapsed_s > start_wall) p.steps_per_s = double(t.steps() - start_step) / (p.elapsed_s - start_wall);
    p.state = t.steps() < t.config().td3().critic_warmup_steps() ? "warmup" : "training";
    const auto& c = t.td3().last_critic_stats();
    if (t.td3().critic_updates() > 0)
      p.extra = fmt::format("critic loss {:.4g}, Q {:.4g}", 0.5 * (c.loss[0] + c.loss[1]), -t.td3().last_actor_stats().loss);
    return p;
  };
  spdlog::info("training to step {} from step {} ({} update workers), output in {}", out.total_steps, start_step,
               trainer.td3().workers(), out.directory);
  // A fresh buffer's pages are cleared on another thread during the warm-up, whose simulation
  // leaves the second core idle (ReplayBuffer::populate_pages; about 0.3 s for 1M steps).
  const std::jthread populate = populate_pages_in_background(trainer.replay());
  while (trainer.steps() < out.total_steps) {
    // Advance to the next point where something is written or logged; on a terminal the
    // progress line is also rewritten about twice a second in between.
    std::uint64_t next = out.total_steps;
    for (std::uint64_t interval : {out.curve_interval_steps, out.checkpoint_interval_steps,
                                   out.progress_in_place ? std::uint64_t{0} : out.progress_interval_steps,
                                   out.validation_interval_steps})
      if (interval > 0) next = std::min(next, (trainer.steps() / interval + 1) * interval);
    // The stop request is polled every 1,000 steps: well below a second of training.
    while (trainer.steps() < next) {
      trainer.step();
      if (trainer.steps() % 1000 != 0) continue;
      if (out.stop_requested && out.stop_requested()) break;
      if (out.progress_in_place && now_s() - last_progress_s >= 0.5) {
        progress_printer.update(progress_of(trainer), 0);
        last_progress_s = now_s();
      }
    }
    if (trainer.steps() < next) {
      progress_printer.finish();
      spdlog::warn("stop requested at step {}", trainer.steps());
      break;
    }
    const std::uint64_t s = trainer.steps();
    // Validation first, so that the curve record of the same step carries its survival.
    if (out.validation_interval_steps > 0 && s % out.validation_interval_steps == 0 && s < out.total_steps &&
        out.on_validation_point)
      out.on_validation_point(trainer);
    if (out.curve_interval_steps > 0 && s % out.curve_interval_steps == 0) curve.write(trainer.take_curve_record());
    if (!out.progress_in_place && out.progress_interval_steps > 0 && s % out.progress_interval_steps == 0)
      progress_printer.update(progress_of(trainer), 0, true);
    if (out.checkpoint_interval_steps > 0 && s % out.checkpoint_interval_steps == 0 && s < out.total_steps) {
      progress_printer.finish();
      // Streamed from the buffer on this thread, as the learner service's are not: a background
      // write holds a copy of the buffer meanwhile (tried: the paper's run then peaked at 557 MB
      // resident instead of 256 MB, above the 512 MB it may take). At the default 250,000-step
      // interval a 1M-step run writes three.
      const std::string path =
          write_periodic_checkpoint((dir / "checkpoints").string(), s, out.checkpoints_kept, trainer.checkpoint_header(),
                                    out.checkpoint_replay ? &trainer.replay() : nullptr, write_options);
      spdlog::info("checkpoint {}", path);
    }
  }
  progress_printer.update(progress_of(trainer), 0, true);
  progress_printer.finish();
  TrainResult result;
  result.steps = trainer.steps();
  result.wall_s = trainer.wall_s();
  policy::save_snapshot(trainer.snapshot(), (dir / "policy.pb").string());
  learner::write_checkpoint((dir / "checkpoint.pb").string(), trainer.checkpoint_header(),
                            out.checkpoint_replay ? &trainer.replay() : nullptr, write_options);
  spdlog::info("wrote {} and {} after {:.1f} s", (dir / "policy.pb").string(), (dir / "checkpoint.pb").string(),
               trainer.wall_s());
  if (out.evaluate) {
    const double start = now_s();
    result.evaluation = evaluate_policy(trainer.config().environment(), trainer.policy(), out.evaluation);
    result.evaluation_wall_s = now_s() - start;
    result.other_actor_evaluation =
        evaluate_policy(trainer.config().environment(), nn::MlpFunction(trainer.other_actor()), out.evaluation);
    spdlog::info("evaluation: survival rate {:.2f}, mean episode {:.1f} steps, position rmse {:.3f} m ({:.1f} s)",
                 result.evaluation->survival_rate, result.evaluation->mean_episode_steps,
                 result.evaluation->position_rmse_m, result.evaluation_wall_s);
  }
  return result;
}

}  // namespace l2f::learner
