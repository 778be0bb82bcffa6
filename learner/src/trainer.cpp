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

Trainer::Trainer(const TrainerOptions& options)
    : config_(options.config),
      seed_(options.seed),
      run_id_(options.run_id.empty() ? default_run_id(options.seed) : options.run_id),
      parameters_(environment_parameters<float>(options.config.environment())),
      env_(parameters_),
      schedule_(UpdateSchedule::from_config(options.config.td3())),
      environment_rng_(Rng::derived(options.seed, kEnvironmentStream)),
      exploration_rng_(Rng::derived(options.seed, kExplorationStream)) {
  config::validate(config_);
  td3_ = std::make_unique<Td3>(config_.td3(), parameters_.actor_observation_size(), layout::kCriticObservationSize,
                               seed_, options.workers);
  replay_ = std::make_unique<ReplayBuffer>(config_.td3().replay_capacity(), parameters_.action_history_length);
  exploration_std_ = static_cast<float>(config_.td3().exploration_noise_std());
  reuse_critic_batch_ = options.reuse_critic_batch;
  deploy_actor_target_ = options.deploy_actor_target;
  observation_.resize(static_cast<std::size_t>(parameters_.actor_observation_size()));
  next_observation_.resize(observation_.size());
  episode_actions_.reserve(4 * std::size_t{config_.environment().termination().episode_step_limit()});
  started_at_s_ = now_s();
  record_step_ = steps_;
  record_wall_s_ = wall_s();
  start_episode();
}

Trainer::Trainer(const checkpoint::CheckpointHeader& header, const std::string& path)
    : config_(header.config()),
      seed_(header.trainer().seed()),
      run_id_(header.trainer().run_id()),
      parameters_(environment_parameters<float>(header.config().environment())),
      env_(parameters_),
      schedule_(UpdateSchedule::from_config(header.config().td3())) {
  if (!header.has_trainer()) throw CheckpointError("checkpoint " + path + " holds no single-process trainer state");
  try {
    config::validate(config_);
  } catch (const std::exception& e) {
    throw CheckpointError("checkpoint " + path + " has an invalid config: " + e.what());
  }
  const auto& t = header.trainer();
  td3_ = std::make_unique<Td3>(config_.td3(), parameters_.actor_observation_size(), layout::kCriticObservationSize,
                               seed_, static_cast<int>(std::max<std::uint32_t>(t.workers(), 1)));
  restore_td3(header.td3(), *td3_);
  replay_ = std::make_unique<ReplayBuffer>(config_.td3().replay_capacity(), parameters_.action_history_length);
  exploration_std_ = static_cast<float>(config_.td3().exploration_noise_std());
  reuse_critic_batch_ = t.reuse_critic_batch();
  deploy_actor_target_ = t.deploy_actor_target();
  environment_rng_.set_state(restore_rng(t.environment_rng()));
  exploration_rng_.set_state(restore_rng(t.exploration_rng()));
  steps_ = t.environment_steps();
  policy_version_ = t.policy_version();
  episodes_finished_ = t.episodes_finished();
  episodes_since_record_ = t.episodes_since_record();
  episode_steps_since_record_ = t.episode_steps_since_record();
  wall_before_s_ = t.wall_s();

  // The episode in progress: its start, then its actions again (the simulator is deterministic).
  const auto& e = t.episode();
  const auto n_obs = static_cast<std::size_t>(parameters_.actor_observation_size());
  if (e.initial_state_size() != static_cast<int>(QuadrotorState<float>::kSize) ||
      e.state_size() != static_cast<int>(QuadrotorState<float>::kSize) || e.disturbance_size() != 6 ||
      e.actions_size() % 4 != 0 || e.actor_observation_size() != static_cast<int>(n_obs) ||
      e.actions_size() / 4 >= static_cast<int>(config_.environment().termination().episode_step_limit()))
    throw CheckpointError("checkpoint " + path + " has a malformed episode state");
  episode_id_ = e.episode_id();
  std::copy(e.initial_state().begin(), e.initial_state().end(), episode_start_.data());
  Disturbance<float> d;
  std::copy(e.disturbance().begin(), e.disturbance().begin() + 3, d.force_n.begin());
  std::copy(e.disturbance().begin() + 3, e.disturbance().end(), d.torque_nm.begin());
  initial_history_action_ = e.initial_history_action();
  if (e.dynamics_sample_size() != 0) {
    if (e.dynamics_sample_size() != DynamicsSample<float>::kSize)
      throw CheckpointError("checkpoint " + path + " has a malformed episode dynamics sample");
    std::array<float, DynamicsSample<float>::kSize> factors;
    std::copy(e.dynamics_sample().begin(), e.dynamics_sample().end(), factors.begin());
    for (float f : factors)
      if (!(f > 0) || !std::isfinite(f))
        throw CheckpointError("checkpoint " + path + " has a non-positive episode dynamics factor");
    env_.set_dynamics_sample(DynamicsSample<float>::from_array(factors));
  }
  env_.reset_to(episode_start_, d, initial_history_action_);
  episode_actions_.reserve(4 * std::size_t{config_.environment().termination().episode_step_limit()});
  for (int i = 0; i < e.actions_size(); i += 4) {
    const std::array<float, 4> a{e.actions(i), e.actions(i + 1), e.actions(i + 2), e.actions(i + 3)};
    const auto outcome = env_.step(a);
    if (outcome.done()) throw CheckpointError("checkpoint " + path + ": the stored episode ends before its last step");
    episode_actions_.insert(episode_actions_.end(), a.begin(), a.end());
  }
  if (std::memcmp(env_.state().data(), e.state().data(), sizeof(float) * QuadrotorState<float>::kSize) != 0)
    throw CheckpointError("checkpoint " + path + ": replaying the stored episode does not reach its stored state");
  observation_.assign(e.actor_observation().begin(), e.actor_observation().end());
  next_observation_.resize(n_obs);
  started_at_s_ = now_s();
  record_step_ = steps_;
  record_wall_s_ = wall_s();
}

Trainer::~Trainer() = default;

std::unique_ptr<Trainer> Trainer::resume(const std::string& checkpoint_path) {
  std::unique_ptr<Trainer> trainer;
  read_checkpoint(checkpoint_path, [&](const checkpoint::CheckpointHeader& header) -> ReplayBuffer* {
    trainer.reset(new Trainer(header, checkpoint_path));
    return header.has_replay() ? trainer->replay_.get() : nullptr;
  });
  return trainer;
}

double Trainer::wall_s() const { return wall_before_s_ + (now_s() - started_at_s_); }

void Trainer::start_episode() {
  env_.reset(environment_rng_);
  episode_start_ = env_.state();
  initial_history_action_ = env_.action_history().at(0)[0];
  episode_actions_.clear();
  env_.observe_actor(observation_.data(), environment_rng_);
}

void Trainer::step() {
  env_.observe_critic(critic_observation_.data());
  std::array<float, 4> action;
  td3_->act(observation_.data(), action.data());
  float noise[4];
  exploration_rng_.fill_normal(noise, 4);
  for (int i = 0; i < 4; ++i)
    action[static_cast<std::size_t>(i)] =
        std::clamp(action[static_cast<std::size_t>(i)] + exploration_std_ * noise[i], -1.0f, 1.0f);
  const auto outcome = env_.step(action);
  env_.observe_actor(next_observation_.data(), environment_rng_);

  record_.episode_id = episode_id_;
  record_.step_in_episode = env_.step_count() - 1;
  std::copy_n(observation_.begin(), layout::kActorStateSize, record_.actor_state.begin());
  record_.critic_observation = critic_observation_;
  record_.action = action;
  record_.reward = outcome.reward;
  record_.terminated = outcome.terminated();
  record_.truncated = outcome.truncated;
  record_.initial_history_action = initial_history_action_;
  if (outcome.done()) {
    std::copy_n(next_observation_.begin(), layout::kActorStateSize, record_.next_actor_state.begin());
    env_.observe_critic(record_.next_critic_observation.data());
  }
  // A rejected step (non-finite state of a diverged episode) is counted by the buffer; the
  // episode ends with it, since a non-finite state terminates.
  replay_->add(record_);
  episode_actions_.insert(episode_actions_.end(), action.begin(), action.end());
  ++steps_;

  // Updates due after this step, critic first (the actor update uses the updated critic). Only
  // from a buffer that can be sampled: with the paper's warm-up that is always so.
  if (replay_->sampleable() > 0) {
    const std::uint64_t critic_due = schedule_.critic_updates_due(steps_);
    bool critic_updated = false;
    while (td3_->critic_updates() < critic_due) {
      td3_->update_critic(*replay_);
      critic_updated = true;
    }
    const std::uint64_t actor_due = schedule_.actor_updates_due(steps_);
    while (td3_->actor_updates() < actor_due) {
      // Reusing the batch only within this step keeps a resumed run exact (batches are not
      // checkpointed).
      if (reuse_critic_batch_ && critic_updated && td3_->actor_may_reuse_critic_batch())
        td3_->update_actor_on_critic_batch();
      else
        td3_->update_actor(*replay_);
    }
  }

  if (outcome.done()) {
    ++episodes_finished_;
    ++episodes_since_record_;
    episode_steps_since_record_ += env_.step_count();
    ++episode_id_;
    start_episode();
  } else {
    observation_.swap(next_observation_);
  }
}

CurveRecord Trainer::take_curve_record() {
  CurveRecord r;
  r.step = steps_;
  r.wall_s = wall_s();
  r.episodes = episodes_since_record_;
  if (episodes_since_record_ > 0)
    r.mean_episode_steps = static_cast<double>(episode_steps_since_record_) / static_cast<double>(episodes_since_record_);
  r.critic_updates = td3_->critic_updates();
  r.actor_updates = td3_->actor_updates();
  if (r.critic_updates > 0) {
    const auto& c = td3_->last_critic_stats();
    r.critic_loss = 0.5 * (c.loss[0] + c.loss[1]);
  }
  if (r.actor_updates > 0) r.actor_loss = td3_->last_actor_stats().loss;
  if (record_wall_s_ >= 0 && r.wall_s > record_wall_s_)
    r.transitions_per_s = static_cast<double>(steps_ - record_step_) / (r.wall_s - record_wall_s_);
  record_step_ = steps_;
  record_wall_s_ = r.wall_s;
  episodes_since_record_ = 0;
  episode_steps_since_record_ = 0;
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
  save_rng(environment_rng_, t->mutable_environment_rng());
  save_rng(exploration_rng_, t->mutable_exploration_rng());
  t->set_policy_version(policy_version_);
  t->set_episodes_since_record(episodes_since_record_);
  t->set_episode_steps_since_record(episode_steps_since_record_);
  t->set_episodes_finished(episodes_finished_);
  t->set_wall_s(wall_s());
  t->set_reuse_critic_batch(reuse_critic_batch_);
  t->set_deploy_actor_target(deploy_actor_target_);
  auto* e = t->mutable_episode();
  e->set_episode_id(episode_id_);
  assign_floats(e->mutable_initial_state(), episode_start_.data(), episode_start_.data() + QuadrotorState<float>::kSize);
  const auto& d = env_.disturbance();
  assign_floats(e->mutable_disturbance(), d.force_n.begin(), d.force_n.end());
  for (float v : d.torque_nm) e->add_disturbance(v);
  e->set_initial_history_action(initial_history_action_);
  if (parameters_.randomization.enabled()) {
    const auto factors = env_.dynamics_sample().as_array();
    assign_floats(e->mutable_dynamics_sample(), factors.begin(), factors.end());
  }
  assign_floats(e->mutable_actions(), episode_actions_.begin(), episode_actions_.end());
  assign_floats(e->mutable_state(), env_.state().data(), env_.state().data() + QuadrotorState<float>::kSize);
  assign_floats(e->mutable_actor_observation(), observation_.begin(), observation_.end());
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
    if (out.curve_interval_steps > 0 && s % out.curve_interval_steps == 0) curve.write(trainer.take_curve_record());
    if (!out.progress_in_place && out.progress_interval_steps > 0 && s % out.progress_interval_steps == 0)
      progress_printer.update(progress_of(trainer), 0, true);
    if (out.validation_interval_steps > 0 && s % out.validation_interval_steps == 0 && s < out.total_steps &&
        out.on_validation_point)
      out.on_validation_point(trainer);
    if (out.checkpoint_interval_steps > 0 && s % out.checkpoint_interval_steps == 0 && s < out.total_steps) {
      progress_printer.finish();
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
