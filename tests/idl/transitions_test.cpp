// The physical checks of transitions (check_steps, transition_bounds): real actor data of the
// paper's environment always passes, also when the policy slams the motors and episodes end one
// step past the limits; every absurd value is refused under its own reason; the bounds follow
// the configuration.
#include <gtest/gtest.h>

#include <functional>
#include <limits>

#include "l2f/actor/actor.hpp"
#include "l2f/config.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/rng.hpp"

namespace l2f::idl {
namespace {

using learner::StepRecord;

config::RunConfig paper_config() {
  config::RunConfig c;
  config::validate(c);
  return c;
}

// Steps of a real actor of `config`'s environment whose policy answers random full-scale
// actions (each motor at -1 or +1, changing every few steps): attitudes and rates race to the
// limits and episodes end there.
std::vector<StepRecord> extreme_actor_steps(const config::RunConfig& config, int environments, int steps,
                                            std::uint64_t seed) {
  actor::VectorAdder adder;
  actor::ActorOptions options;
  options.actor_id = 5;
  options.environments = environments;
  options.seed = seed;
  actor::QuadrotorActor a(environment_parameters<float>(config.environment()), options, &adder);
  auto policy = std::make_shared<actor::VersionedPolicy>();
  auto rng = std::make_shared<Rng>(seed + 1);
  auto t = std::make_shared<int>(0);
  policy->act = [rng, t](const Eigen::MatrixXf&, Eigen::MatrixXf& actions) {
    if ((*t)++ % 5 == 0)
      for (Eigen::Index i = 0; i < actions.size(); ++i) actions.data()[i] = rng->uniform01() < 0.5 ? -1.0f : 1.0f;
  };
  a.set_policy(policy);
  for (int k = 0; k < steps; ++k) a.step();
  return adder.steps;
}

// Steps of a real actor hovering (episodes run into the time limit and are truncated).
std::vector<StepRecord> hovering_actor_steps(const config::RunConfig& config, int environments, int steps) {
  actor::VectorAdder adder;
  actor::ActorOptions options;
  options.actor_id = 5;
  options.environments = environments;
  options.exploration_noise_std = 0;
  actor::QuadrotorActor a(environment_parameters<float>(config.environment()), options, &adder);
  auto policy = std::make_shared<actor::VersionedPolicy>();
  const float hover = 2 * environment_parameters<float>(config.environment()).dynamics.hover_throttle() - 1;
  policy->act = [hover](const Eigen::MatrixXf&, Eigen::MatrixXf& actions) { actions.setConstant(hover); };
  a.set_policy(policy);
  for (int k = 0; k < steps; ++k) a.step();
  return adder.steps;
}

TransitionBatchHeader header_of(std::uint32_t actor_id) {
  TransitionBatchHeader h;
  h.actor_id = actor_id;
  return h;
}

// Every step alone through check_steps; the first rejection, if any, as text.
std::string first_rejection(const TransitionBounds& bounds, const std::vector<StepRecord>& steps) {
  for (const auto& s : steps)
    if (auto r = check_steps(bounds, header_of(s.actor_id), std::span(&s, 1))) return r->reason + ": " + r->detail;
  return "";
}

TEST(TransitionBounds, RealActorStepsPassAlsoAtTheLimits) {
  const auto config = paper_config();
  const auto bounds = transition_bounds(config);
  const auto steps = extreme_actor_steps(config, 32, 1500, 3);
  std::size_t terminated = 0;
  for (const auto& s : steps) terminated += s.terminated;
  ASSERT_GT(terminated, 500u) << "the full-scale policy should end many episodes at the limits";
  EXPECT_EQ(first_rejection(bounds, steps), "");

  // Exact hover starts without disturbance, so that episodes run into the time limit.
  auto calm = config;
  calm.mutable_environment()->mutable_initial_state()->set_hover_start_probability(1);
  calm.mutable_environment()->mutable_disturbance()->set_force_std_n(0);
  calm.mutable_environment()->mutable_disturbance()->set_torque_xy_std_nm(0);
  calm.mutable_environment()->mutable_disturbance()->set_torque_z_std_nm(0);
  calm.mutable_environment()->mutable_initial_state()->set_motor_throttle(
      environment_parameters<double>(config.environment()).dynamics.hover_throttle());
  config::validate(calm);
  const auto hovering = hovering_actor_steps(calm, 8, 1100);
  std::size_t truncated = 0;
  for (const auto& s : hovering) truncated += s.truncated;
  ASSERT_GT(truncated, 0u) << "a hovering actor should reach the time limit";
  EXPECT_EQ(first_rejection(transition_bounds(calm), hovering), "");
}

TEST(TransitionBounds, RealActorStepsPassWithoutErrorIntegralTerminationAndWithZeroTerminalReward) {
  auto config = paper_config();
  config.mutable_environment()->mutable_termination()->set_error_integral_termination(false);
  config.mutable_environment()->mutable_termination()->set_position_integrand(config::SQUARED_NORM);
  config.mutable_environment()->mutable_reward()->set_zero_on_termination(true);
  const auto steps = extreme_actor_steps(config, 16, 1500, 7);
  EXPECT_EQ(first_rejection(transition_bounds(config), steps), "");
}

// One real step of the actor, changed by `corrupt`, must be refused with `reason`.
struct Case {
  const char* reason;
  std::function<void(StepRecord&, TransitionBatchHeader&)> corrupt;
};

TEST(TransitionBounds, AbsurdValuesAreRefusedByReason) {
  const auto config = paper_config();
  const auto bounds = transition_bounds(config);
  const auto steps = extreme_actor_steps(config, 4, 300, 11);
  const StepRecord* final_step = nullptr;
  const StepRecord* plain_step = nullptr;
  for (const auto& s : steps) {
    if ((s.terminated || s.truncated) && !final_step) final_step = &s;
    if (!s.terminated && !s.truncated && s.step_in_episode > 0 && !plain_step) plain_step = &s;
  }
  ASSERT_TRUE(final_step && plain_step);
  const float inf = std::numeric_limits<float>::max();
  const std::vector<Case> cases{
      {"reward_not_constant", [](StepRecord& s, TransitionBatchHeader&) { s.reward = -1e30f; }},
      {"reward_not_constant", [](StepRecord& s, TransitionBatchHeader&) { s.reward = 1e6f; }},
      {"reward_not_constant", [](StepRecord& s, TransitionBatchHeader&) { s.reward = 0.999f; }},
      {"out_of_bounds", [](StepRecord& s, TransitionBatchHeader&) { s.critic_observation[9] = 1e30f; }},
      {"out_of_bounds", [](StepRecord& s, TransitionBatchHeader&) { s.actor_state[3] = 1000; }},
      {"out_of_bounds", [](StepRecord& s, TransitionBatchHeader&) { s.actor_state[12] = 1e9f; }},
      {"out_of_bounds", [](StepRecord& s, TransitionBatchHeader&) { s.actor_state[0] = 0.7f; }},
      {"out_of_bounds", [inf](StepRecord& s, TransitionBatchHeader&) { s.critic_observation[0] = inf; }},
      {"out_of_bounds", [](StepRecord& s, TransitionBatchHeader&) { s.critic_observation[26] = 1.5f; }},
      {"rotation_not_unit",
       [](StepRecord& s, TransitionBatchHeader&) {
         for (int i = 5; i < 8; ++i) s.critic_observation[static_cast<std::size_t>(i)] *= 0.9f;
       }},
      {"action_range", [](StepRecord& s, TransitionBatchHeader&) { s.action[2] = 1.5f; }},
      {"action_range", [](StepRecord& s, TransitionBatchHeader&) { s.initial_history_action = -1.01f; }},
      {"inconsistent_flags", [](StepRecord& s, TransitionBatchHeader&) { s.terminated = s.truncated = true; }},
      {"step_in_episode_range", [](StepRecord& s, TransitionBatchHeader&) { s.step_in_episode = 500; }},
      {"step_in_episode_range", [](StepRecord& s, TransitionBatchHeader&) { s.truncated = true; }},
      {"actor_id_range",
       [](StepRecord& s, TransitionBatchHeader& h) { h.actor_id = s.actor_id = 0xFFFFFFFFu; }},
      {"actor_id_range", [](StepRecord& s, TransitionBatchHeader& h) { h.actor_id = s.actor_id = 256; }},
      {"env_id_range", [](StepRecord& s, TransitionBatchHeader&) { s.env_id = 0xFFFFFFFFu; }},
  };
  for (const auto& c : cases) {
    StepRecord s = *plain_step;
    auto h = header_of(s.actor_id);
    c.corrupt(s, h);
    const auto r = check_steps(bounds, h, std::span(&s, 1));
    ASSERT_TRUE(r) << c.reason << ": accepted";
    EXPECT_EQ(r->reason, c.reason) << r->detail;
    EXPECT_FALSE(r->detail.empty());
  }
  // The next observations of a final step are checked too.
  StepRecord s = *final_step;
  s.next_critic_observation[15] = 1e9f;
  const auto r = check_steps(bounds, header_of(s.actor_id), std::span(&s, 1));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->reason, "out_of_bounds");
  EXPECT_NE(r->detail.find("next_critic_observation[15]"), std::string::npos) << r->detail;
  // The untouched steps pass.
  EXPECT_FALSE(check_steps(bounds, header_of(plain_step->actor_id), std::span(plain_step, 1)));
  EXPECT_FALSE(check_steps(bounds, header_of(final_step->actor_id), std::span(final_step, 1)));
}

TEST(TransitionBounds, FollowTheConfiguration) {
  auto config = paper_config();
  const auto paper = transition_bounds(config);
  config.mutable_environment()->mutable_termination()->set_position_limit_m(1.2);
  config.mutable_environment()->mutable_termination()->set_episode_step_limit(1000);
  config.mutable_environment()->mutable_reward()->set_constant_reward(2.5);
  config.mutable_environment()->mutable_reward()->set_zero_on_termination(true);
  config.mutable_service()->set_max_actors(1000);
  const auto wider = transition_bounds(config);
  EXPECT_NEAR(paper.actor_state[0] - 0.6f, wider.actor_state[0] - 1.2f, 1e-5) << "same margin on the new limit";
  EXPECT_GT(paper.actor_state[0], 0.6f);
  EXPECT_LT(paper.actor_state[0], 0.62f) << "ten noise standard deviations (1 mm each) above the limit";
  EXPECT_EQ(wider.reward, 2.5f);
  EXPECT_EQ(wider.terminal_reward, 0.0f);
  EXPECT_EQ(wider.episode_step_limit, 1000u);
  EXPECT_EQ(wider.max_actors, 1000u);
  EXPECT_GT(wider.critic_observation[0], paper.critic_observation[0]) << "longer episodes, larger integrals";

  // A terminated step carries the terminal reward, every other step the constant.
  StepRecord s;
  s.actor_state[3] = s.actor_state[7] = s.actor_state[11] = 1;
  s.critic_observation[5] = s.critic_observation[9] = s.critic_observation[13] = 1;
  s.step_in_episode = 3;
  s.reward = 2.5f;
  EXPECT_FALSE(check_steps(wider, header_of(0), std::span(&s, 1)));
  s.terminated = true;
  s.next_actor_state = s.actor_state;
  s.next_critic_observation = s.critic_observation;
  const auto r = check_steps(wider, header_of(0), std::span(&s, 1));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->reason, "reward_not_constant");
  s.reward = 0;
  EXPECT_FALSE(check_steps(wider, header_of(0), std::span(&s, 1)));
}

// The back-pressure bound is a number of steps (how far an actor's data may run ahead of the
// learner, service.transition_steps_in_flight), counted in whole batches of the run's size,
// within [2, 256] batches.
TEST(TransitionsQos, BatchesInFlightHoldTheConfiguredStepsWhateverTheBatchSize) {
  EXPECT_EQ(transition_batches_in_flight(256, 1024), 4) << "256-step batches, 1024 steps (the defaults)";
  EXPECT_EQ(transition_batches_in_flight(64, 2048), 32) << "64-step batches";
  EXPECT_EQ(transition_batches_in_flight(100, 2048), 21) << "rounded up to whole batches";
  EXPECT_EQ(transition_batches_in_flight(64, 16384), 256) << "the window until 2026-12-24";
  EXPECT_EQ(transition_batches_in_flight(1, 2048), kTransitionBatchesInFlight) << "at most";
  EXPECT_EQ(transition_batches_in_flight(0, 100), 100) << "0 steps per batch counts as 1";
  EXPECT_EQ(transition_batches_in_flight(4096, 2048), kMinTransitionBatchesInFlight) << "at least";
  EXPECT_EQ(transition_batches_in_flight(256, 0), kMinTransitionBatchesInFlight) << "an empty window";
}

// The window of the run's configuration is the resource limit of the stream's readers and
// writers (what blocks an actor), on top of KEEP_ALL history.
TEST(TransitionsQos, TheConfiguredWindowIsTheResourceLimit) {
  const config::ServiceConfig service;
  const dds::Qos qos = transitions_qos(service.transitions_per_batch(), service.transition_steps_in_flight());
  int32_t max_samples = 0, max_instances = 0, max_samples_per_instance = 0;
  ASSERT_TRUE(dds_qget_resource_limits(qos.get(), &max_samples, &max_instances, &max_samples_per_instance));
  EXPECT_EQ(max_samples, 4) << "1024 steps in batches of 256";
  EXPECT_EQ(max_samples_per_instance, 4);
  dds_history_kind_t history{};
  int32_t depth = 0;
  ASSERT_TRUE(dds_qget_history(qos.get(), &history, &depth));
  EXPECT_EQ(history, DDS_HISTORY_KEEP_ALL);
  ASSERT_TRUE(dds_qget_resource_limits(transitions_qos(64, 16384).get(), &max_samples, &max_instances,
                                       &max_samples_per_instance));
  EXPECT_EQ(max_samples, 256) << "16384 steps in batches of 64";
}

}  // namespace
}  // namespace l2f::idl
