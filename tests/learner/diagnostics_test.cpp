// The training probe (learner/include/l2f/learner/diagnostics.hpp): the start states are the
// evaluation protocol's, the start Q is min(Q1, Q2) of the online networks there, the saturation
// counts action components at the tanh limits on replay states, and measuring changes nothing.
#include "l2f/learner/diagnostics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"

namespace l2f::learner {
namespace {

config::Td3Config small_td3() {
  config::Td3Config td3;
  td3.mutable_actor()->set_hidden_width(16);
  td3.mutable_critic()->set_hidden_width(16);
  td3.set_batch_size(32);
  return td3;
}

Td3 make_td3(std::uint64_t seed = 3) {
  return Td3(small_td3(), layout::kActorObservationSize, layout::kCriticObservationSize, seed, 1);
}

// One truncated episode of `steps` hover-like steps into `replay`.
void add_episode(ReplayBuffer& replay, std::uint64_t episode, std::uint32_t steps) {
  StepRecord r;
  r.episode_id = episode;
  for (std::uint32_t t = 0; t < steps; ++t) {
    r.step_in_episode = t;
    r.actor_state.fill(0.01f * static_cast<float>(t % 7));
    r.critic_observation.fill(0.02f);
    r.action = {0.1f, -0.1f, 0.2f, 0.0f};
    r.truncated = t + 1 == steps;
    ASSERT_TRUE(replay.add(r)) << "step " << t;
  }
}

// The output layer of `network` made constant: its weights zero, its biases `bias`.
void set_constant_output(nn::Mlp<float>& network, const std::vector<float>& bias) {
  const int last = network.layer_count() - 1;
  network.weights(last).setZero();
  ASSERT_EQ(network.biases(last).size(), static_cast<Eigen::Index>(bias.size()));
  for (std::size_t i = 0; i < bias.size(); ++i) network.biases(last)[static_cast<Eigen::Index>(i)] = bias[i];
}

TEST(TrainingProbe, StartsAreTheEvaluationProtocolsWhateverTheTrainingRanges) {
  config::EnvironmentConfig wide;
  wide.mutable_initial_state()->set_position_range_m(0.5);
  wide.mutable_initial_state()->set_hover_start_probability(0.9);
  const TrainingProbe probe(wide, 300);
  const auto& actor = probe.start_actor_observations();
  const auto& critic = probe.start_critic_observations();
  ASSERT_EQ(actor.cols(), 300);
  int at_origin = 0;
  for (Eigen::Index i = 0; i < actor.cols(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const float p = actor(layout::kPosition + k, i);
      EXPECT_LE(std::abs(p), 0.2f) << "start " << i << " position " << k << ": " << p << ", paper range 0.2 m";
      EXPECT_EQ(critic(layout::kCriticPosition + k, i), p) << "noise-free: the critic's position is the actor's";
    }
    if (actor.col(i).head(3).isZero()) ++at_origin;
    EXPECT_EQ(critic(layout::kCriticPositionErrorIntegral, i), 0.0f) << "start " << i;
    EXPECT_EQ(critic(layout::kCriticOrientationErrorIntegral, i), 0.0f) << "start " << i;
    // Every history slot holds the start throttle's action (0.5 -> 0, FACTS section 3).
    EXPECT_TRUE(actor.col(i).tail(actor.rows() - layout::kActorStateSize).isZero()) << "start " << i;
  }
  EXPECT_EQ(at_origin, 0) << "hover starts among the probe's (evaluation has none)";
  const TrainingProbe again(config::EnvironmentConfig{}, 300);
  EXPECT_EQ(again.start_actor_observations(), actor) << "the starts depend on the training ranges";
}

TEST(TrainingProbe, StartQIsTheLowerOfTheTwoCriticsAtEachStart) {
  Td3 td3 = make_td3();
  ReplayBuffer replay(2000);
  add_episode(replay, 0, 200);
  TrainingProbe probe(config::EnvironmentConfig{}, 64, 128);

  // Against a second computation, start by start, through Td3::act and one-column passes.
  const TrainingDiagnostics d = probe.measure(td3, replay);
  double sum = 0, lowest = 1e300;
  nn::MlpWorkspace<float> workspace;
  for (int i = 0; i < probe.starts(); ++i) {
    float action[4];
    td3.act(probe.start_actor_observations().col(i).data(), action);
    Eigen::VectorXf input(layout::kCriticObservationSize + 4);
    input.head(layout::kCriticObservationSize) = probe.start_critic_observations().col(i);
    for (int k = 0; k < 4; ++k) input[layout::kCriticObservationSize + k] = action[k];
    const float q1 = td3.critic(0).forward(input, workspace)(0, 0);
    const float q2 = td3.critic(1).forward(input, workspace)(0, 0);
    sum += std::min(q1, q2);
    lowest = std::min(lowest, static_cast<double>(std::min(q1, q2)));
  }
  EXPECT_NEAR(d.start_q_mean, sum / probe.starts(), 1e-5) << "mean start Q";
  EXPECT_NEAR(d.start_q_min, lowest, 1e-6) << "lowest start Q";
  EXPECT_LE(d.start_q_min, d.start_q_mean);

  // Constant critics: the lower one, not the first nor the mean of both.
  set_constant_output(td3.critic(0), {7.0f});
  set_constant_output(td3.critic(1), {3.0f});
  const TrainingDiagnostics constant = probe.measure(td3, replay);
  EXPECT_FLOAT_EQ(constant.start_q_mean, 3.0f) << "start Q of critics at 7 and 3";
  EXPECT_FLOAT_EQ(constant.start_q_min, 3.0f);
}

TEST(TrainingProbe, SaturationIsTheShareOfActionComponentsAtTheTanhLimits) {
  Td3 td3 = make_td3();
  ReplayBuffer replay(2000);
  TrainingProbe probe(config::EnvironmentConfig{}, 16, 256);
  EXPECT_TRUE(std::isnan(probe.measure(td3, replay).actor_saturation)) << "an empty buffer has no states";
  add_episode(replay, 0, 300);

  set_constant_output(td3.actor(), {10.0f, -10.0f, 0.0f, 2.0f});  // tanh: 1, -1, 0, 0.964
  EXPECT_DOUBLE_EQ(probe.measure(td3, replay).actor_saturation, 0.5) << "two of four components saturated";
  set_constant_output(td3.actor(), {10.0f, 10.0f, 10.0f, -10.0f});
  EXPECT_DOUBLE_EQ(probe.measure(td3, replay).actor_saturation, 1.0);
  set_constant_output(td3.actor(), {0.0f, 0.5f, -0.5f, 1.0f});
  EXPECT_DOUBLE_EQ(probe.measure(td3, replay).actor_saturation, 0.0);
}

TEST(TrainingProbe, MeasuringChangesNeitherTheNetworksNorTheirResults) {
  Td3 td3 = make_td3(11);
  ReplayBuffer replay(2000);
  add_episode(replay, 0, 400);
  const Eigen::VectorXf actor_before = td3.actor().parameters();
  const Eigen::VectorXf critic_before = td3.critic(0).parameters();
  TrainingProbe probe(config::EnvironmentConfig{});
  const TrainingDiagnostics first = probe.measure(td3, replay);
  const TrainingDiagnostics second = probe.measure(td3, replay);
  EXPECT_EQ(td3.actor().parameters(), actor_before);
  EXPECT_EQ(td3.critic(0).parameters(), critic_before);
  EXPECT_EQ(first.start_q_mean, second.start_q_mean);
  EXPECT_EQ(first.actor_saturation, second.actor_saturation) << "the replay draw depends on the buffer only";
}

TEST(TrainingProbe, RejectsEmptyProbesAndNetworksOfAnotherEnvironment) {
  EXPECT_THROW(TrainingProbe(config::EnvironmentConfig{}, 0), std::invalid_argument);
  EXPECT_THROW(TrainingProbe(config::EnvironmentConfig{}, 8, 0), std::invalid_argument);
  Td3 short_history(small_td3(), layout::actor_observation_size(4), layout::kCriticObservationSize, 1, 1);
  ReplayBuffer replay(100);
  TrainingProbe probe(config::EnvironmentConfig{}, 8);
  EXPECT_THROW(probe.measure(short_history, replay), std::invalid_argument);
}

}  // namespace
}  // namespace l2f::learner
