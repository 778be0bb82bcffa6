#include "l2f/actor/actor.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace l2f::actor {

QuadrotorActor::QuadrotorActor(const EnvironmentParameters<float>& parameters, const ActorOptions& options,
                               Adder* adder, VariableSource* source, EnvironmentObserver* observer)
    : options_(options),
      adder_(adder),
      source_(source),
      observer_(observer),
      exploration_rng_(Rng::derived(options.seed, options.exploration_stream)),
      exploration_noise_std_(options.exploration_noise_std) {
  if (options.environments < 1) throw std::invalid_argument("QuadrotorActor needs at least one environment");
  const auto n = static_cast<std::size_t>(options.environments);
  if (!options.environment_streams.empty() && options.environment_streams.size() != n)
    throw std::invalid_argument("QuadrotorActor: " + std::to_string(options.environment_streams.size()) +
                                " environment streams for " + std::to_string(n) + " environments");
  envs_.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    envs_.emplace_back(parameters);
    const std::uint64_t stream = options.environment_streams.empty()
                                     ? (static_cast<std::uint64_t>(options.actor_id) << 20) + i + 1
                                     : options.environment_streams[i];
    env_rngs_.push_back(Rng::derived(options.seed, stream));
  }
  episode_ids_.assign(n, 0);
  initial_history_action_.assign(n, 0.0f);
  observations_.resize(parameters.actor_observation_size(), options.environments);
  actions_.resize(layout::kActionSize, options.environments);
  for (std::size_t i = 0; i < n; ++i) {
    active_.push_back(i);
    start_episode(i, static_cast<Eigen::Index>(i));
  }
  std::fill(episode_ids_.begin(), episode_ids_.end(), options.first_episode_id);
}

void QuadrotorActor::set_exploration_noise_std(float std) {
  if (!(std::isfinite(std) && std >= 0))
    throw std::invalid_argument("QuadrotorActor: exploration noise std " + std::to_string(std) + ", expected >= 0");
  exploration_noise_std_ = std;
}

bool QuadrotorActor::update() {
  if (source_ == nullptr) return false;
  auto latest = source_->latest();
  if (!latest || latest == policy_) return false;
  policy_ = std::move(latest);
  return true;
}

std::uint64_t actor_episode_base() {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::system_clock::now().time_since_epoch()).count();
  return static_cast<std::uint64_t>(ns) / 64;
}

void QuadrotorActor::start_episode(std::size_t env, Eigen::Index column, Termination ended_by) {
  const bool by_integral =
      ended_by == Termination::kPositionErrorIntegral || ended_by == Termination::kOrientationErrorIntegral;
  if (by_integral && envs_[env].parameters().termination.continue_after_error_integral_termination &&
      !options_.evaluation_starts)
    envs_[env].continue_from_current_state();
  else
    envs_[env].reset(env_rngs_[env], options_.evaluation_starts);
  ++episode_ids_[env];
  initial_history_action_[env] = envs_[env].action_history().at(0)[0];
  envs_[env].observe_actor(observations_.col(column).data(), env_rngs_[env]);
}

void QuadrotorActor::step() {
  if (!policy_) throw std::logic_error("QuadrotorActor::step without a policy");
  if (active_.empty()) throw std::logic_error("QuadrotorActor::step after every episode ended");
  const auto batch = static_cast<Eigen::Index>(active_.size());
  actions_.resize(layout::kActionSize, batch);
  policy_->act(observations_, actions_);
  if (actions_.rows() != layout::kActionSize || actions_.cols() != batch)
    throw std::invalid_argument("policy returned " + std::to_string(actions_.rows()) + " x " +
                                std::to_string(actions_.cols()) + " actions for " + std::to_string(batch) +
                                " observations, expected 4 x " + std::to_string(batch));
  const bool explore = options_.exploration_noise_std != 0.0f;
  learner::StepRecord record;
  record.actor_id = options_.actor_id;
  std::size_t kept = 0;  // environments still flying, compacted to the front of the batch
  for (Eigen::Index column = 0; column < batch; ++column) {
    const std::size_t i = active_[static_cast<std::size_t>(column)];
    auto& env = envs_[i];
    std::array<float, 4> action;
    float noise[4] = {0, 0, 0, 0};
    if (explore) exploration_rng_.fill_normal(noise, 4);
    for (int k = 0; k < 4; ++k) {
      action[static_cast<std::size_t>(k)] = flown_action(actions_(k, column) + exploration_noise_std_ * noise[k]);
    }
    if (adder_ != nullptr) {
      record.env_id = static_cast<std::uint32_t>(i);
      record.episode_id = episode_ids_[i];
      record.step_in_episode = env.step_count();
      record.initial_history_action = initial_history_action_[i];
      std::copy_n(observations_.col(column).data(), layout::kActorStateSize, record.actor_state.begin());
      env.observe_critic(record.critic_observation.data());
      record.action = action;
    }

    const auto outcome = env.step(action);
    if (observer_ != nullptr) observer_->observe_step(static_cast<int>(i), env, outcome);
    const bool done = outcome.done();
    ++since_last_.steps;
    if (done) {
      ++since_last_.episodes;
      since_last_.episode_steps_sum += env.step_count();
      if (outcome.terminated()) since_last_.count_termination(outcome.termination);
      since_last_.truncated += outcome.truncated;
    }
    if (done && options_.single_episode) continue;  // leaves the batch
    // Its next observation goes to the first free column (the one it leaves is read no more).
    const auto to = static_cast<Eigen::Index>(kept);
    active_[kept++] = i;
    // The noisy observation of the new state: the next step's input, and the explicit next
    // state of a final step.
    env.observe_actor(observations_.col(to).data(), env_rngs_[i]);
    if (adder_ != nullptr) {
      record.reward = outcome.reward;
      record.terminated = outcome.terminated();
      record.truncated = outcome.truncated;
      if (done) {
        std::copy_n(observations_.col(to).data(), layout::kActorStateSize, record.next_actor_state.begin());
        env.observe_critic(record.next_critic_observation.data());
      }
      adder_->add(record);
    }
    if (done) start_episode(i, to, outcome.termination);
  }
  active_.resize(kept);
  observations_.conservativeResize(Eigen::NoChange, static_cast<Eigen::Index>(kept));
}

void ActorStatistics::add(const ActorStatistics& other) {
  steps += other.steps;
  episodes += other.episodes;
  episode_steps_sum += other.episode_steps_sum;
  terminated += other.terminated;
  truncated += other.truncated;
  for (std::size_t i = 0; i < terminated_by.size(); ++i) terminated_by[i] += other.terminated_by[i];
}

ActorStatistics QuadrotorActor::take_statistics() {
  ActorStatistics s = since_last_;
  total_.add(s);
  since_last_ = {};
  return s;
}

QuadrotorActor::State QuadrotorActor::save_state() const {
  if (options_.single_episode) throw std::logic_error("QuadrotorActor::save_state of a single-episode actor");
  State out;
  out.environments.resize(envs_.size());
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    auto& o = out.environments[i];
    o.state = envs_[i].state();
    o.disturbance = envs_[i].disturbance();
    o.dynamics_sample = envs_[i].dynamics_sample();
    const auto& h = envs_[i].action_history();
    o.action_history.assign(h.window(), h.window() + layout::kActionSize * h.length());
    o.step_count = envs_[i].step_count();
    o.episode_id = episode_ids_[i];
    o.initial_history_action = initial_history_action_[i];
    const auto column = observations_.col(static_cast<Eigen::Index>(i));
    o.actor_observation.assign(column.data(), column.data() + column.size());
    o.rng = env_rngs_[i].state();
  }
  out.exploration_rng = exploration_rng_.state();
  out.since_last = since_last_;
  out.total = total_;
  return out;
}

void QuadrotorActor::restore_state(const State& state) {
  if (options_.single_episode) throw std::logic_error("QuadrotorActor::restore_state of a single-episode actor");
  if (state.environments.size() != envs_.size())
    throw std::invalid_argument("actor state has " + std::to_string(state.environments.size()) +
                                " environments, expected " + std::to_string(envs_.size()));
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    const auto& s = state.environments[i];
    if (s.actor_observation.size() != static_cast<std::size_t>(observations_.rows()) ||
        s.action_history.size() != static_cast<std::size_t>(layout::kActionSize * envs_[i].action_history().length()))
      throw std::invalid_argument("actor state of environment " + std::to_string(i) + " has the wrong size");
    if (s.step_count >= envs_[i].parameters().termination.episode_step_limit)
      throw std::invalid_argument("actor state of environment " + std::to_string(i) + " is past the episode limit");
    envs_[i].set_dynamics_sample(s.dynamics_sample);
    envs_[i].restore(s.state, s.disturbance, s.action_history.data(), s.step_count);
    episode_ids_[i] = s.episode_id;
    initial_history_action_[i] = s.initial_history_action;
    std::copy(s.actor_observation.begin(), s.actor_observation.end(),
              observations_.col(static_cast<Eigen::Index>(i)).data());
    env_rngs_[i].set_state(s.rng);
  }
  exploration_rng_.set_state(state.exploration_rng);
  since_last_ = state.since_last;
  total_ = state.total;
}

}  // namespace l2f::actor
