// The evaluation protocol's rollouts (FACTS.md section 9) on the actor loop, with synthetic
// policies whose outcome is known.
#include "l2f/actor/evaluation.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "l2f/config.hpp"

namespace l2f {
namespace {

BatchPolicy constant_policy(float action) {
  return [action](const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions) {
    actions.setConstant(4, observations.cols(), action);
  };
}

// Starts exactly at rest at the origin, no disturbance, no noise: the dynamics are analytic.
EnvironmentParameters<float> rest_start_parameters(float motor_throttle) {
  EnvironmentParameters<float> P = evaluation_parameters<float>(config::EnvironmentConfig{});
  P.initial_state.position_range_m = 0;
  P.initial_state.max_orientation_angle_rad = 0;
  P.initial_state.linear_velocity_range_mps = 0;
  P.initial_state.angular_velocity_range_radps = 0;
  P.initial_state.motor_throttle = motor_throttle;
  P.force_std_n = P.torque_xy_std_nm = P.torque_z_std_nm = 0;
  P.position_noise_std_m = P.orientation_noise_std = 0;
  P.linear_velocity_noise_std_mps = P.angular_velocity_noise_std_radps = 0;
  return P;
}

TEST(Evaluation, FreeFallFromRestTerminatesAtTheAnalyticStep) {
  // Motors off from throttle 0: z(t) = -g t^2 / 2 (RK4 is exact on it), so the box |z| <= 0.6 m
  // is left first at t = 0.35 s, step 35 (z = -0.6009 m; step 34 is at -0.567 m).
  const auto P = rest_start_parameters(0.0f);
  EvaluationOptions options;
  options.episodes = 7;
  const EvaluationResult r = evaluate_policy(P, constant_policy(-1.0f), options);
  EXPECT_EQ(r.episodes, 7);
  EXPECT_EQ(r.survival_rate, 0.0) << "nothing survives a free fall";
  EXPECT_FALSE(r.final_position_error_m.has_value()) << "final error is undefined without survivors";
  EXPECT_DOUBLE_EQ(r.mean_episode_steps, 35.0);
  ASSERT_EQ(r.episode_steps.size(), 7u);
  for (auto steps : r.episode_steps) EXPECT_EQ(steps, 35u);
  EXPECT_EQ(r.termination_counts.at("position"), 7);
  double sum_squared = 0, sum_speed = 0;
  for (int k = 1; k <= 35; ++k) {
    const double t = 0.01 * k;
    const double z = 0.5 * 9.81 * t * t;
    sum_squared += z * z;
    sum_speed += 9.81 * t;
  }
  EXPECT_NEAR(r.position_rmse_m, std::sqrt(sum_squared / 35), 1e-4) << "rmse of the free-fall path";
  EXPECT_NEAR(r.mean_speed_mps, sum_speed / 35, 1e-4) << "mean speed of the free-fall path";
  EXPECT_NEAR(r.xy_std[0], 0.0, 1e-9);
  EXPECT_NEAR(r.xy_mean[1], 0.0, 1e-9);
}

TEST(Evaluation, ExactHoverSurvivesEveryEpisodeAtTheOrigin) {
  const float hover = QuadrotorParameters<float>{}.hover_throttle();
  const auto P = rest_start_parameters(hover);
  EvaluationOptions options;
  options.episodes = 3;
  options.record_trajectories = true;
  const EvaluationResult r = evaluate_policy(P, constant_policy(2.0f * hover - 1.0f), options);
  EXPECT_EQ(r.survival_rate, 1.0);
  EXPECT_DOUBLE_EQ(r.mean_episode_steps, 500.0);
  EXPECT_EQ(r.termination_counts.at("none"), 3);
  ASSERT_TRUE(r.final_position_error_m.has_value());
  // In float the hover throttle's thrust is off by about 1e-5 g: about 1 mm of drift in 5 s.
  EXPECT_LT(*r.final_position_error_m, 5e-3) << "hover drifts only by float rounding";
  EXPECT_LT(r.position_rmse_m, 5e-3);
  EXPECT_LT(r.mean_speed_mps, 2e-3);
  ASSERT_EQ(r.trajectories_m.size(), 3u);
  EXPECT_EQ(r.trajectories_m[0].size(), 500u);
}

// The reference's evaluation rules: exact hover from rest with the paper's observation noise and
// disturbances (a constant force of m g / 20 per axis, std) drifts out of the box; with both off
// it stays at the origin, and the policy sees the true state.
TEST(Evaluation, ReferenceRulesFlyWithoutObservationNoiseAndDisturbances) {
  const float hover = QuadrotorParameters<float>{}.hover_throttle();
  auto P = rest_start_parameters(hover);
  const EnvironmentParameters<float> paper = evaluation_parameters<float>(config::EnvironmentConfig{});
  P.force_std_n = paper.force_std_n;
  P.torque_xy_std_nm = paper.torque_xy_std_nm;
  P.torque_z_std_nm = paper.torque_z_std_nm;
  P.position_noise_std_m = paper.position_noise_std_m;
  P.orientation_noise_std = paper.orientation_noise_std;
  P.linear_velocity_noise_std_mps = paper.linear_velocity_noise_std_mps;
  P.angular_velocity_noise_std_radps = paper.angular_velocity_noise_std_radps;
  double largest_observed_offset_m = 0;
  const BatchPolicy hover_and_watch = [&](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    if (obs.cols() > 0) largest_observed_offset_m = std::max<double>(largest_observed_offset_m, obs.col(0).head(3).norm());
    actions.setConstant(4, obs.cols(), 2.0f * hover - 1.0f);
  };
  EvaluationOptions options;
  options.episodes = 20;
  const EvaluationResult facts = evaluate_policy(P, hover_and_watch, options);
  EXPECT_LT(facts.survival_rate, 0.5) << "open-loop hover under FACTS section 9 disturbances";
  options.observation_noise = false;
  options.disturbances = false;
  largest_observed_offset_m = 0;
  const EvaluationResult reference = evaluate_policy(P, hover_and_watch, options);
  EXPECT_EQ(reference.survival_rate, 1.0) << "open-loop hover without disturbances";
  ASSERT_TRUE(reference.final_position_error_m.has_value());
  EXPECT_LT(*reference.final_position_error_m, 5e-3) << "final position error without disturbances [m]";
  EXPECT_LT(largest_observed_offset_m, 5e-3) << "largest position the policy saw without noise [m]";
}

TEST(Evaluation, TerminationOnTheLastStepIsNotSurvival) {
  // A 35-step limit meets the free fall's termination on its last step (FACTS section 9).
  auto P = rest_start_parameters(0.0f);
  P.termination.episode_step_limit = 35;
  EvaluationOptions options;
  options.episodes = 2;
  const EvaluationResult r = evaluate_policy(P, constant_policy(-1.0f), options);
  EXPECT_EQ(r.survival_rate, 0.0);
  P.termination.episode_step_limit = 34;
  const EvaluationResult s = evaluate_policy(P, constant_policy(-1.0f), options);
  EXPECT_EQ(s.survival_rate, 1.0) << "the fall is still inside the box at step 34";
}

// The lockstep batch must give each episode exactly what a lone rollout with its own stream
// gives: same starts for every policy, nothing leaking between episodes.
TEST(Evaluation, BatchEqualsIndependentEpisodesOnThePaperStarts) {
  const config::EnvironmentConfig environment;
  const auto P = evaluation_parameters<float>(environment);
  // A damping policy that reacts to the observation, so noise and state both matter.
  const BatchPolicy policy = [](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    for (Eigen::Index c = 0; c < obs.cols(); ++c)
      for (int m = 0; m < 4; ++m)
        actions(m, c) = std::tanh(0.33f - 0.5f * obs(layout::kLinearVelocity + 2, c) - 0.3f * obs(2, c) +
                                  0.01f * static_cast<float>(m) * obs(layout::kAngularVelocity, c));
  };
  EvaluationOptions options;
  options.episodes = 12;
  options.seed = 77;
  const EvaluationResult batch = evaluate_policy(environment, policy, options);
  ASSERT_EQ(batch.episode_steps.size(), 12u);
  for (int i = 0; i < options.episodes; ++i) {
    Rng rng = Rng::derived(options.seed, static_cast<std::uint64_t>(i));
    QuadrotorEnvironment<float> env(P);
    env.reset(rng, true);
    std::uint32_t steps = 0;
    Eigen::MatrixXf obs(P.actor_observation_size(), 1), action(4, 1);
    for (;;) {
      env.observe_actor(obs.col(0).data(), rng);
      policy(obs, action);
      const auto out = env.step({action(0, 0), action(1, 0), action(2, 0), action(3, 0)});
      ++steps;
      if (out.done()) break;
    }
    EXPECT_EQ(batch.episode_steps[static_cast<std::size_t>(i)], steps) << "episode " << i;
  }
}

TEST(Evaluation, SameSeedSameResultOtherSeedOtherStarts) {
  const config::EnvironmentConfig environment;
  EvaluationOptions options;
  options.episodes = 20;
  options.seed = 5;
  const auto a = evaluate_policy(environment, constant_policy(-1.0f), options);
  const auto b = evaluate_policy(environment, constant_policy(-1.0f), options);
  EXPECT_EQ(a.episode_steps, b.episode_steps);
  EXPECT_EQ(a.position_rmse_m, b.position_rmse_m);
  options.seed = 6;
  const auto c = evaluate_policy(environment, constant_policy(-1.0f), options);
  EXPECT_NE(a.position_rmse_m, c.position_rmse_m) << "another seed gives other starts";
  EXPECT_EQ(a.survival_rate, 0.0);
  // Motors off from the paper's starts: out of the box below within about 0.6 s.
  for (auto steps : a.episode_steps) {
    EXPECT_GE(steps, 1u);
    EXPECT_LE(steps, 80u);
  }
}

TEST(Evaluation, TrainingConfigStartsAndLimitsDoNotChangeTheProtocol) {
  config::EnvironmentConfig changed;
  changed.mutable_initial_state()->set_position_range_m(0.01);
  changed.mutable_initial_state()->set_hover_start_probability(1.0);
  changed.mutable_termination()->set_position_limit_m(0.3);
  EvaluationOptions options;
  options.episodes = 10;
  const auto paper = evaluate_policy(config::EnvironmentConfig{}, constant_policy(-1.0f), options);
  const auto other = evaluate_policy(changed, constant_policy(-1.0f), options);
  EXPECT_EQ(paper.episode_steps, other.episode_steps);
}

TEST(Evaluation, BadInputIsAClearError) {
  const config::EnvironmentConfig environment;
  EvaluationOptions options;
  options.episodes = 0;
  EXPECT_THROW(evaluate_policy(environment, constant_policy(0.0f), options), std::invalid_argument);
  options.episodes = 3;
  const BatchPolicy wrong = [](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    actions.setZero(3, obs.cols());
  };
  EXPECT_THROW(evaluate_policy(environment, wrong, options), std::invalid_argument);
  EXPECT_THROW(evaluate_policy(environment, BatchPolicy{}, options), std::invalid_argument);
}

TEST(Evaluation, NanActionsTerminateWithoutPoisoningTheStatistics) {
  const config::EnvironmentConfig environment;
  EvaluationOptions options;
  options.episodes = 4;
  const auto r = evaluate_policy(environment, constant_policy(std::nanf("")), options);
  EXPECT_EQ(r.survival_rate, 0.0);
  EXPECT_TRUE(std::isfinite(r.position_rmse_m)) << r.position_rmse_m;
  EXPECT_TRUE(std::isfinite(r.xy_std[0])) << r.xy_std[0];
}

}  // namespace
}  // namespace l2f
