// Actor tests: what the actor hands its adder is exactly what its environments did.
#include "l2f/actor/actor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <tuple>

#include "l2f/config.hpp"

namespace l2f::actor {
namespace {

EnvironmentParameters<float> parameters() { return environment_parameters<float>(config::EnvironmentConfig{}); }

// A policy that records what it saw and answers a fixed action pattern.
struct RecordingPolicy {
  std::vector<Eigen::MatrixXf> seen;
  float level = 0.3f;
  std::shared_ptr<VersionedPolicy> make(std::uint64_t version) {
    auto p = std::make_shared<VersionedPolicy>();
    p->version = version;
    p->act = [this](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
      seen.push_back(obs);
      actions.setConstant(level);
    };
    return p;
  }
};

TEST(QuadrotorActor, RequiresAPolicy) {
  VectorAdder adder;
  QuadrotorActor actor(parameters(), ActorOptions{}, &adder);
  EXPECT_FALSE(actor.has_policy());
  EXPECT_THROW(actor.step(), std::logic_error);
}

TEST(QuadrotorActor, RecordsMatchWhatThePolicySaw) {
  VectorAdder adder;
  ActorOptions options;
  options.actor_id = 3;
  options.environments = 4;
  options.seed = 9;
  QuadrotorActor actor(parameters(), options, &adder);
  RecordingPolicy policy;
  actor.set_policy(policy.make(7));
  EXPECT_EQ(actor.policy_version(), 7u);
  const int steps = 300;
  for (int t = 0; t < steps; ++t) actor.step();
  ASSERT_EQ(adder.steps.size(), static_cast<std::size_t>(steps * 4));
  ASSERT_EQ(policy.seen.size(), static_cast<std::size_t>(steps));

  // Rebuilds each observation's action history from the episode's own earlier actions.
  std::map<std::pair<std::uint32_t, std::uint64_t>, std::vector<std::array<float, 4>>> episode_actions;
  std::map<std::uint32_t, std::uint64_t> last_episode;
  int finals = 0;
  for (std::size_t k = 0; k < adder.steps.size(); ++k) {
    const auto& r = adder.steps[k];
    const int t = static_cast<int>(k / 4);
    const auto env = static_cast<Eigen::Index>(k % 4);
    ASSERT_EQ(r.actor_id, 3u);
    ASSERT_EQ(r.env_id, static_cast<std::uint32_t>(env));
    const Eigen::VectorXf seen = policy.seen[static_cast<std::size_t>(t)].col(env);
    for (int i = 0; i < 18; ++i) ASSERT_EQ(r.actor_state[i], seen(i)) << "actor state value " << i << " record " << k;
    auto& actions = episode_actions[{r.env_id, r.episode_id}];
    ASSERT_EQ(r.step_in_episode, actions.size()) << "step index in episode, record " << k;
    if (actions.empty() && last_episode.count(r.env_id)) {
      ASSERT_EQ(r.episode_id, last_episode[r.env_id] + 1) << "episode ids rise by one";
    }
    last_episode[r.env_id] = r.episode_id;
    for (int slot = 0; slot < 32; ++slot) {
      const int back = 32 - slot;  // slot 31 is the previous action
      const int index = static_cast<int>(actions.size()) - back;
      for (int c = 0; c < 4; ++c) {
        const float expected = index >= 0 ? actions[static_cast<std::size_t>(index)][c] : r.initial_history_action;
        ASSERT_EQ(seen(18 + 4 * slot + c), expected) << "history slot " << slot << " motor " << c << " record " << k;
      }
    }
    for (float a : r.action) ASSERT_TRUE(a >= -1 && a <= 1) << "action outside [-1, 1]: " << a;
    actions.push_back(r.action);
    EXPECT_FALSE(r.terminated && r.truncated);
    finals += r.terminated || r.truncated;
    EXPECT_FLOAT_EQ(r.reward, 1.0f);
  }
  // A constant 0.3 action plus noise falls out of the box within a few hundred steps.
  EXPECT_GT(finals, 0) << "no episode ended in " << steps << " steps";
  const auto stats = actor.take_statistics();
  EXPECT_EQ(stats.steps, static_cast<std::uint64_t>(steps * 4));
  EXPECT_EQ(stats.episodes, static_cast<std::uint64_t>(finals));
}

// Counts the terminations the environments report, by reason, independently of the actor.
struct TerminationCounter final : EnvironmentObserver {
  std::map<Termination, std::uint64_t> terminated;
  std::uint64_t truncated = 0;
  void observe_step(int, const QuadrotorEnvironment<float>&, const StepOutcome<float>& outcome) override {
    if (outcome.terminated()) ++terminated[outcome.termination];
    truncated += outcome.truncated;
  }
};

// The actor counts each terminated episode under its reason, the counts sum to the
// terminations, and take_statistics() hands them over once. With the motors off every episode
// falls out of the box (a 0.6 m fall reaches about 3.4 m/s, far from the 50 m/s limit); with a
// position error-integral threshold of 0.001 m s every one ends by the integral first (at
// throttle 0.5 even a hover start, rising, passes it within about 0.1 s, well inside the box).
TEST(QuadrotorActor, CountsEachTerminationByItsReason) {
  const auto run = [](const config::EnvironmentConfig& environment, float level) {
    ActorOptions options;
    options.environments = 3;
    options.seed = 4;
    options.exploration_noise_std = 0;
    TerminationCounter counter;
    QuadrotorActor actor(environment_parameters<float>(environment), options, nullptr, nullptr, &counter);
    RecordingPolicy policy;
    policy.level = level;
    actor.set_policy(policy.make(1));
    for (int t = 0; t < 400; ++t) actor.step();
    const ActorStatistics stats = actor.take_statistics();
    std::uint64_t by_reason = 0;
    for (const Termination reason : kTerminationReasons) {
      EXPECT_EQ(stats.terminated_by_reason(reason), counter.terminated[reason])
          << termination_name(reason) << " terminations: actor against environment";
      by_reason += stats.terminated_by_reason(reason);
    }
    EXPECT_EQ(by_reason, stats.terminated) << "terminations by reason against all terminations";
    EXPECT_EQ(stats.truncated, counter.truncated);
    EXPECT_EQ(stats.terminated_by_reason(Termination::kNone), 0u);
    const ActorStatistics again = actor.take_statistics();
    EXPECT_EQ(again.terminated, 0u);
    EXPECT_EQ(again.terminated_by, (std::array<std::uint64_t, ActorStatistics::kTerminationReasonCount>{}))
        << "counts handed over twice";
    EXPECT_EQ(actor.total_statistics().terminated_by, stats.terminated_by) << "the totals";
    return stats;
  };
  config::EnvironmentConfig box_only;
  box_only.mutable_termination()->set_error_integral_termination(false);
  const ActorStatistics falling = run(box_only, -1.0f);
  EXPECT_GT(falling.terminated, 3u) << "episodes with the motors off";
  EXPECT_EQ(falling.terminated_by_reason(Termination::kPosition), falling.terminated)
      << "position-limit terminations of falling episodes";

  config::EnvironmentConfig tight;
  tight.mutable_termination()->set_position_error_integral_threshold(0.001);
  const ActorStatistics integral = run(tight, 0.0f);
  EXPECT_GT(integral.terminated, 100u);
  EXPECT_EQ(integral.terminated_by_reason(Termination::kPositionErrorIntegral), integral.terminated)
      << "position error-integral terminations with a 0.001 m s threshold";
}

// termination.continue_after_error_integral_termination: after an error-integral termination the
// next episode starts where the flight was (the terminal step's next state, integrals 0, the
// same disturbance), a new episode to the replay; without it, and after the box, from the sampler.
TEST(QuadrotorActor, AnErrorIntegralTerminationCanContinueTheFlightAsANewEpisode) {
  const auto episodes_after_integral = [](bool continue_flight, float level) {
    config::EnvironmentConfig environment;
    environment.mutable_termination()->set_position_error_integral_threshold(0.02);
    environment.mutable_termination()->set_continue_after_error_integral_termination(continue_flight);
    ActorOptions options;
    options.environments = 2;
    options.seed = 11;
    VectorAdder adder;
    TerminationCounter counter;
    QuadrotorActor actor(environment_parameters<float>(environment), options, &adder, nullptr, &counter);
    RecordingPolicy policy;
    policy.level = level;
    actor.set_policy(policy.make(1));
    for (int t = 0; t < 600; ++t) actor.step();
    const auto limits = environment_parameters<float>(environment).termination;
    // Per environment: each final step, then the first step of the next episode.
    int continued = 0, fresh = 0;
    std::map<std::uint32_t, const learner::StepRecord*> last_final;
    for (const auto& r : adder.steps) {
      if (const auto it = last_final.find(r.env_id); it != last_final.end() && it->second != nullptr) {
        const learner::StepRecord& f = *it->second;
        EXPECT_EQ(r.step_in_episode, 0u);
        EXPECT_EQ(r.episode_id, f.episode_id + 1);
        bool same_place = true;
        for (int i = 0; i < 3; ++i)
          same_place &= r.critic_observation[layout::kCriticPosition + i] ==
                        f.next_critic_observation[layout::kCriticPosition + i];
        bool same_disturbance = true;
        for (int i = 0; i < 6; ++i)
          same_disturbance &= r.critic_observation[layout::kCriticForce + i] ==
                              f.next_critic_observation[layout::kCriticForce + i];
        const bool by_integral =
            f.terminated && termination_of_critic_observation(limits, f.next_critic_observation.data()) ==
                                Termination::kPositionErrorIntegral;
        if (same_place && same_disturbance) {
          ++continued;
          EXPECT_TRUE(continue_flight && by_integral) << "a flight went on after a final step that was not an "
                                                      << "error-integral termination, or with the option off";
          EXPECT_EQ(r.critic_observation[layout::kCriticPositionErrorIntegral], 0.0f);
          EXPECT_EQ(r.critic_observation[layout::kCriticOrientationErrorIntegral], 0.0f);
        } else {
          ++fresh;
          EXPECT_FALSE(continue_flight && by_integral) << "an error-integral termination started afresh";
        }
      }
      last_final[r.env_id] = (r.terminated || r.truncated) ? &r : nullptr;
    }
    return std::pair{continued, fresh};
  };
  // Hovering near the target (action 0: throttle 0.5, climbing slowly), episodes end by the
  // integral and the flight goes on, until it climbs out of the box.
  const auto [on_continued, on_fresh] = episodes_after_integral(true, 0.0f);
  EXPECT_GT(on_continued, 5) << "flights continued after an error-integral termination";
  EXPECT_GT(on_fresh, 0) << "fresh starts after the box";
  const auto [off_continued, off_fresh] = episodes_after_integral(false, 0.0f);
  EXPECT_EQ(off_continued, 0) << "flights continued with the option off";
  EXPECT_GT(off_fresh, 5);
}

// set_exploration_noise_std scales the noise on the policy's action: actors of one seed draw the
// same noise, so an actor at half the std deviates from the policy by half as much wherever
// neither clamps, and one at 0 flies the policy's own action. Bad stds are refused.
TEST(QuadrotorActor, ExplorationNoiseStdCanBeChangedAndScalesTheNoise) {
  ActorOptions options;
  options.environments = 3;
  options.seed = 5;
  VectorAdder full_adder, half_adder, zero_adder;
  QuadrotorActor full(parameters(), options, &full_adder), half(parameters(), options, &half_adder),
      zero(parameters(), options, &zero_adder);
  RecordingPolicy policy;
  policy.level = 0.1f;
  for (auto* actor : {&full, &half, &zero}) actor->set_policy(policy.make(1));
  half.set_exploration_noise_std(0.15f);
  zero.set_exploration_noise_std(0.0f);
  EXPECT_FLOAT_EQ(half.exploration_noise_std(), 0.15f);
  for (int t = 0; t < 50; ++t)
    for (auto* actor : {&full, &half, &zero}) actor->step();
  ASSERT_EQ(full_adder.steps.size(), half_adder.steps.size());
  ASSERT_EQ(full_adder.steps.size(), zero_adder.steps.size());
  int compared = 0;
  for (std::size_t k = 0; k < full_adder.steps.size(); ++k) {
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(zero_adder.steps[k].action[c], 0.1f) << "action of the actor without noise, record " << k;
      const float full_deviation = full_adder.steps[k].action[c] - 0.1f;
      if (std::abs(full_deviation) >= 0.85f) continue;  // clamped at -1 or 1 with the full std
      EXPECT_NEAR(half_adder.steps[k].action[c] - 0.1f, 0.5f * full_deviation, 1e-5f)
          << "deviation at half the std against half the deviation at the full std, record " << k;
      ++compared;
    }
  }
  EXPECT_GT(compared, 500);
  EXPECT_THROW(full.set_exploration_noise_std(-0.1f), std::invalid_argument);
  EXPECT_THROW(full.set_exploration_noise_std(std::nanf("")), std::invalid_argument);
}

TEST(QuadrotorActor, NextStateOfNonFinalStepIsTheNextRecord) {
  VectorAdder adder;
  ActorOptions options;
  options.environments = 1;
  QuadrotorActor actor(parameters(), options, &adder);
  RecordingPolicy policy;
  actor.set_policy(policy.make(1));
  for (int t = 0; t < 200; ++t) actor.step();
  for (std::size_t k = 0; k + 1 < adder.steps.size(); ++k) {
    const auto& r = adder.steps[k];
    const auto& next = adder.steps[k + 1];
    if (r.terminated || r.truncated) {
      EXPECT_EQ(next.step_in_episode, 0u);
      EXPECT_NE(r.next_critic_observation, (std::array<float, 30>{})) << "final step without its next state";
    } else {
      EXPECT_EQ(next.episode_id, r.episode_id);
      EXPECT_EQ(next.step_in_episode, r.step_in_episode + 1);
    }
  }
}

TEST(QuadrotorActor, SameSeedSameRecordsAndRestoreContinuesExactly) {
  VectorAdder a, b;
  ActorOptions options;
  options.environments = 2;
  options.seed = 4;
  RecordingPolicy pa, pb;
  QuadrotorActor actor_a(parameters(), options, &a);
  actor_a.set_policy(pa.make(1));
  for (int t = 0; t < 150; ++t) actor_a.step();
  const auto saved = actor_a.save_state();
  for (int t = 0; t < 150; ++t) actor_a.step();

  QuadrotorActor actor_b(parameters(), options, &b);
  actor_b.set_policy(pb.make(1));
  actor_b.restore_state(saved);
  for (int t = 0; t < 150; ++t) actor_b.step();
  ASSERT_EQ(b.steps.size(), 300u);
  for (std::size_t k = 0; k < b.steps.size(); ++k) {
    const auto& x = a.steps[300 + k];
    const auto& y = b.steps[k];
    ASSERT_EQ(x.actor_state, y.actor_state) << "record " << k << " after restore";
    ASSERT_EQ(x.action, y.action) << "record " << k << " after restore";
    ASSERT_EQ(x.episode_id, y.episode_id);
  }
}

}  // namespace
}  // namespace l2f::actor
