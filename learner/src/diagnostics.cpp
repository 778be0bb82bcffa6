// The training probe (l2f/learner/diagnostics.hpp).
#include "l2f/learner/diagnostics.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"
#include "l2f/rng.hpp"

namespace l2f::learner {

TrainingProbe::TrainingProbe(const config::EnvironmentConfig& environment, int starts, int replay_samples)
    : replay_samples_(replay_samples) {
  if (starts < 1 || replay_samples < 1)
    throw std::invalid_argument("training probe: starts and replay_samples must be >= 1, not " +
                                std::to_string(starts) + " and " + std::to_string(replay_samples));
  const auto parameters = evaluation_parameters<float>(environment);
  QuadrotorEnvironment<float> env(parameters);
  start_actor_observations_.resize(parameters.actor_observation_size(), starts);
  start_critic_observations_.resize(layout::kCriticObservationSize, starts);
  Rng rng(kStartSeed);
  for (int i = 0; i < starts; ++i) {
    env.reset(rng, /*evaluation=*/true);
    env.observe_actor_clean(start_actor_observations_.col(i).data());
    env.observe_critic(start_critic_observations_.col(i).data());
  }
}

TrainingDiagnostics TrainingProbe::measure(const Td3& td3, const ReplayBuffer& replay) {
  if (td3.actor_observation_size() != start_actor_observations_.rows() ||
      td3.critic_observation_size() != start_critic_observations_.rows())
    throw std::invalid_argument("training probe: the networks' observation sizes (" +
                                std::to_string(td3.actor_observation_size()) + ", " +
                                std::to_string(td3.critic_observation_size()) + ") are not the environment's (" +
                                std::to_string(start_actor_observations_.rows()) + ", " +
                                std::to_string(start_critic_observations_.rows()) + ")");
  TrainingDiagnostics d;
  const Eigen::Index n = start_actor_observations_.cols();
  const Eigen::Index critic_rows = start_critic_observations_.rows();
  critic_input_.resize(critic_rows + layout::kActionSize, n);
  critic_input_.topRows(critic_rows) = start_critic_observations_;
  critic_input_.bottomRows(layout::kActionSize) = td3.actor().forward(start_actor_observations_, actor_workspace_);
  Eigen::RowVectorXf q = td3.critic(0).forward(critic_input_, critic_workspace_);
  q = q.cwiseMin(td3.critic(1).forward(critic_input_, critic_workspace_));
  d.start_q_mean = static_cast<double>(q.cast<double>().mean());
  d.start_q_min = static_cast<double>(q.minCoeff());

  if (replay.sampleable() == 0) {
    d.actor_saturation = std::numeric_limits<double>::quiet_NaN();
    return d;
  }
  Rng rng = Rng::derived(kStartSeed, replay.total_added());
  replay.sample(static_cast<std::size_t>(replay_samples_), rng, batch_);
  const auto& actions = td3.actor().forward(batch_.actor_observation, actor_workspace_);
  const auto saturated = (actions.array().abs() >= kSaturatedAction).count();
  d.actor_saturation = static_cast<double>(saturated) / static_cast<double>(actions.size());
  return d;
}

}  // namespace l2f::learner
