// The evaluation protocol's rollouts (l2f/actor/evaluation.hpp, FACTS.md section 9).
#include "l2f/actor/evaluation.hpp"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "l2f/actor/actor.hpp"
#include "l2f/config.hpp"

namespace l2f {
namespace {

// Records where each episode went, step by step.
class EpisodeRecorder final : public actor::EnvironmentObserver {
 public:
  EpisodeRecorder(int episodes, std::uint32_t step_limit) : records(static_cast<std::size_t>(episodes)) {
    const std::size_t expected_steps = std::min<std::size_t>(step_limit, 10000);
    for (auto& r : records) {
      r.position_m.reserve(expected_steps);
      r.speed_mps.reserve(expected_steps);
    }
  }
  void observe_step(int env, const QuadrotorEnvironment<float>& environment,
                    const StepOutcome<float>& outcome) override {
    auto& record = records[static_cast<std::size_t>(env)];
    const auto& s = environment.state();
    record.position_m.push_back(s.position_m);
    const auto& v = s.linear_velocity_mps;
    record.speed_mps.push_back(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
    if (outcome.terminated()) record.termination = outcome.termination;
  }
  std::vector<EpisodeRecord> records;
};

}  // namespace

EvaluationResult evaluate_policy(const config::EnvironmentConfig& environment, const BatchPolicy& policy,
                                 const EvaluationOptions& options) {
  return evaluate_policy(evaluation_parameters<float>(environment), policy, options);
}

EnvironmentParameters<float> flown_parameters(const EnvironmentParameters<float>& flown,
                                              const EvaluationOptions& options) {
  EnvironmentParameters<float> parameters = flown;
  if (!options.observation_noise) {
    parameters.position_noise_std_m = 0;
    parameters.orientation_noise_std = 0;
    parameters.linear_velocity_noise_std_mps = 0;
    parameters.angular_velocity_noise_std_radps = 0;
  }
  if (!options.disturbances) {
    parameters.force_std_n = 0;
    parameters.torque_xy_std_nm = 0;
    parameters.torque_z_std_nm = 0;
  }
  return parameters;
}

EvaluationResult evaluate_policy(const EnvironmentParameters<float>& flown, const BatchPolicy& policy,
                                 const EvaluationOptions& options) {
  const EnvironmentParameters<float> parameters = flown_parameters(flown, options);
  if (options.episodes < 1)
    throw std::invalid_argument("evaluate_policy: episodes = " + std::to_string(options.episodes) + ", must be >= 1");
  if (!policy) throw std::invalid_argument("evaluate_policy: empty policy");
  const std::uint32_t limit = parameters.termination.episode_step_limit;

  // One environment and one random stream per episode: the stream draws the start, the
  // disturbance and then the observation noise, so an episode does not depend on the others.
  actor::ActorOptions actor_options;
  actor_options.environments = options.episodes;
  actor_options.seed = options.seed;
  actor_options.exploration_noise_std = 0;
  actor_options.evaluation_starts = true;
  actor_options.single_episode = true;
  for (int i = 0; i < options.episodes; ++i) actor_options.environment_streams.push_back(static_cast<std::uint64_t>(i));
  EpisodeRecorder recorder(options.episodes, limit);
  auto versioned = std::make_shared<actor::VersionedPolicy>();
  versioned->act = policy;
  actor::FixedVariableSource source(std::move(versioned));
  actor::QuadrotorActor actor(parameters, actor_options, nullptr, &source, &recorder);
  actor.update();
  try {
    while (!actor.done()) actor.step();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("evaluate_policy: ") + e.what());
  }
  return summarize_episodes(recorder.records, limit, options.record_trajectories);
}

}  // namespace l2f
