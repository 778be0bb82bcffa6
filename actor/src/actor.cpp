#include "l2f/actor/actor.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace l2f::actor {

QuadrotorActor::QuadrotorActor(const EnvironmentParameters<float>& parameters, const ActorOptions& options,
                               Adder& adder)
    : options_(options), adder_(adder), exploration_rng_(Rng::derived(options.seed, 0xE7u)) {
  if (options.environments < 1) throw std::invalid_argument("QuadrotorActor needs at least one environment");
  const auto n = static_cast<std::size_t>(options.environments);
  envs_.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    envs_.emplace_back(parameters);
    // Streams keyed by (seed, actor, env) so that actors with the same seed never share one.
    env_rngs_.push_back(Rng::derived(options.seed, (static_cast<std::uint64_t>(options.actor_id) << 20) + i + 1));
  }
  episode_ids_.assign(n, 0);
  initial_history_action_.assign(n, 0.0f);
  observations_.resize(parameters.actor_observation_size(), options.environments);
  actions_.resize(layout::kActionSize, options.environments);
  for (std::size_t i = 0; i < n; ++i) start_episode(i);
  std::fill(episode_ids_.begin(), episode_ids_.end(), options.first_episode_id);
}

std::uint64_t actor_episode_base() {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::system_clock::now().time_since_epoch()).count();
  return static_cast<std::uint64_t>(ns) / 64;
}

void QuadrotorActor::start_episode(std::size_t i) {
  envs_[i].reset(env_rngs_[i]);
  ++episode_ids_[i];
  initial_history_action_[i] = envs_[i].action_history().at(0)[0];
  envs_[i].observe_actor(observations_.col(static_cast<Eigen::Index>(i)).data(), env_rngs_[i]);
}

void QuadrotorActor::step() {
  if (!policy_) throw std::logic_error("QuadrotorActor::step without a policy");
  actions_.resize(layout::kActionSize, observations_.cols());
  policy_->act(observations_, actions_);
  if (actions_.rows() != layout::kActionSize || actions_.cols() != observations_.cols())
    throw std::invalid_argument("policy returned actions of the wrong shape");
  learner::StepRecord record;
  record.actor_id = options_.actor_id;
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    auto& env = envs_[i];
    const auto column = static_cast<Eigen::Index>(i);
    std::array<float, 4> action;
    for (int k = 0; k < 4; ++k) {
      const float noisy = actions_(k, column) + options_.exploration_noise_std * static_cast<float>(exploration_rng_.normal());
      // A non-finite policy output would poison the replay: fly (and store) motors off instead.
      action[k] = std::isfinite(noisy) ? std::clamp(noisy, -1.0f, 1.0f) : -1.0f;
    }
    record.env_id = static_cast<std::uint32_t>(i);
    record.episode_id = episode_ids_[i];
    record.step_in_episode = env.step_count();
    record.initial_history_action = initial_history_action_[i];
    std::copy_n(observations_.col(column).data(), layout::kActorStateSize, record.actor_state.begin());
    env.observe_critic(record.critic_observation.data());
    record.action = action;

    const auto outcome = env.step(action);
    record.reward = outcome.reward;
    record.terminated = outcome.terminated();
    record.truncated = outcome.truncated;
    // The noisy observation of the new state: the next step's input, and the explicit next
    // state of a final step.
    env.observe_actor(observations_.col(column).data(), env_rngs_[i]);
    if (outcome.done()) {
      std::copy_n(observations_.col(column).data(), layout::kActorStateSize, record.next_actor_state.begin());
      env.observe_critic(record.next_critic_observation.data());
    }
    adder_.add(record);

    ++since_last_.steps;
    if (outcome.done()) {
      ++since_last_.episodes;
      since_last_.episode_steps_sum += env.step_count();
      since_last_.terminated += outcome.terminated();
      since_last_.truncated += outcome.truncated;
      start_episode(i);
    }
  }
}

ActorStatistics QuadrotorActor::take_statistics() {
  ActorStatistics s = since_last_;
  total_.steps += s.steps;
  total_.episodes += s.episodes;
  total_.episode_steps_sum += s.episode_steps_sum;
  total_.terminated += s.terminated;
  total_.truncated += s.truncated;
  since_last_ = {};
  return s;
}

std::vector<QuadrotorActor::EnvironmentState> QuadrotorActor::save_state() const {
  std::vector<EnvironmentState> out(envs_.size());
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    auto& o = out[i];
    o.state = envs_[i].state();
    o.disturbance = envs_[i].disturbance();
    const auto& h = envs_[i].action_history();
    o.action_history.assign(h.window(), h.window() + layout::kActionSize * h.length());
    o.step_count = envs_[i].step_count();
    o.episode_id = episode_ids_[i];
    o.initial_history_action = initial_history_action_[i];
    const auto column = observations_.col(static_cast<Eigen::Index>(i));
    o.actor_observation.assign(column.data(), column.data() + column.size());
    o.rng = env_rngs_[i].state();
  }
  return out;
}

void QuadrotorActor::restore_state(const std::vector<EnvironmentState>& state, const Rng::State& exploration_rng) {
  if (state.size() != envs_.size())
    throw std::invalid_argument("actor state has " + std::to_string(state.size()) + " environments, expected " +
                                std::to_string(envs_.size()));
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    const auto& s = state[i];
    if (s.actor_observation.size() != static_cast<std::size_t>(observations_.rows()) ||
        s.action_history.size() != static_cast<std::size_t>(layout::kActionSize * envs_[i].action_history().length()))
      throw std::invalid_argument("actor state of environment " + std::to_string(i) + " has the wrong size");
    envs_[i].restore(s.state, s.disturbance, s.action_history.data(), s.step_count);
    episode_ids_[i] = s.episode_id;
    initial_history_action_[i] = s.initial_history_action;
    std::copy(s.actor_observation.begin(), s.actor_observation.end(),
              observations_.col(static_cast<Eigen::Index>(i)).data());
    env_rngs_[i].set_state(s.rng);
  }
  exploration_rng_.set_state(exploration_rng);
}

}  // namespace l2f::actor
