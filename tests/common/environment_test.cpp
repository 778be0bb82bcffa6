// Episode tests: observation layout, termination vs truncation, error integrals, initial states.
#include "l2f/environment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "l2f/config.hpp"

namespace l2f {
namespace {

EnvironmentParameters<double> default_parameters() { return environment_parameters<double>(config::EnvironmentConfig{}); }

std::array<double, 4> hover_action(const EnvironmentParameters<double>& P) {
  const double a = 2 * P.dynamics.hover_throttle() - 1;
  return {a, a, a, a};
}

QuadrotorState<double> hover_state(const EnvironmentParameters<double>& P) {
  QuadrotorState<double> s;
  s.motor_throttle.fill(P.dynamics.hover_throttle());
  return s;
}

TEST(Observation, ActorSlicesAtTheirIndices) {
  auto P = default_parameters();
  QuadrotorEnvironment<double> env(P);
  QuadrotorState<double> s;
  s.position_m = {0.1, -0.2, 0.3};
  // 90 degrees about z: R = [[0,-1,0],[1,0,0],[0,0,1]].
  s.orientation = {std::sqrt(0.5), 0, 0, std::sqrt(0.5)};
  s.linear_velocity_mps = {1, 2, 3};
  s.angular_velocity_radps = {-1, -2, -3};
  s.motor_throttle = {0.25, 0.5, 0.75, 1.0};
  env.reset_to(s, Disturbance<double>{{0.01, 0.02, 0.03}, {1e-5, 2e-5, 3e-7}});
  std::vector<double> o(static_cast<std::size_t>(layout::kActorObservationSize));
  env.observe_actor_clean(o.data());
  ASSERT_EQ(o.size(), 146u);
  const double expected_R[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(o[layout::kPosition + i], s.position_m[i]) << "position " << i;
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(o[layout::kRotation + i], expected_R[i], 1e-15) << "R row-major " << i;
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(o[layout::kLinearVelocity + i], s.linear_velocity_mps[i]);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(o[layout::kAngularVelocity + i], s.angular_velocity_radps[i]);
  // The history starts at 2u - 1 of the mean throttle (0.625 -> 0.25).
  for (int i = layout::kActionHistory; i < 146; ++i) EXPECT_DOUBLE_EQ(o[i], 0.25) << "history value " << i;

  std::vector<double> c(static_cast<std::size_t>(layout::kCriticObservationSize));
  env.observe_critic(c.data());
  EXPECT_DOUBLE_EQ(c[layout::kCriticPositionErrorIntegral], 0);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(c[layout::kCriticPosition + i], s.position_m[i]);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(c[layout::kCriticRotation + i], expected_R[i], 1e-15);
  EXPECT_DOUBLE_EQ(c[layout::kCriticForce + 1], 0.02);
  EXPECT_DOUBLE_EQ(c[layout::kCriticTorque + 2], 3e-7);
  const double motors[4] = {-0.5, 0, 0.5, 1};
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(c[layout::kCriticMotors + i], motors[i]) << "motor " << i;
}

TEST(Observation, ActionHistoryShiftsOldestFirst) {
  auto P = default_parameters();
  QuadrotorEnvironment<double> env(P);
  env.reset_to(hover_state(P), Disturbance<double>{}, 0.0);
  for (int t = 0; t < 40; ++t) env.step({0.01 * t, 0.01 * t + 0.001, -0.01 * t, 0.3});
  std::vector<double> o(146);
  env.observe_actor_clean(o.data());
  // Slot k holds the action of step 8 + k (40 steps, 32 slots, oldest first).
  for (int k = 0; k < 32; ++k) {
    const int t = 8 + k;
    EXPECT_DOUBLE_EQ(o[layout::kActionHistory + 4 * k + 0], 0.01 * t) << "slot " << k;
    EXPECT_DOUBLE_EQ(o[layout::kActionHistory + 4 * k + 1], 0.01 * t + 0.001) << "slot " << k;
    EXPECT_DOUBLE_EQ(o[layout::kActionHistory + 4 * k + 2], -0.01 * t) << "slot " << k;
  }
}

TEST(Observation, NoiseOnlyOnActorStateValues) {
  auto P = default_parameters();
  QuadrotorEnvironment<double> env(P);
  env.reset_to(hover_state(P), Disturbance<double>{}, 0.0);
  Rng rng(3);
  std::vector<double> clean(146), noisy(146);
  env.observe_actor_clean(clean.data());
  double sum_sq[4] = {0, 0, 0, 0};
  const int n = 4000;
  for (int k = 0; k < n; ++k) {
    env.observe_actor(noisy.data(), rng);
    for (int i = 0; i < 18; ++i) {
      const double e = noisy[i] - clean[i];
      sum_sq[i < 3 ? 0 : i < 12 ? 1 : i < 15 ? 2 : 3] += e * e;
    }
    for (int i = 18; i < 146; ++i) ASSERT_EQ(noisy[i], clean[i]) << "history value " << i << " got noise";
  }
  const double expected[4] = {0.001, 0.001, 0.002, 0.002};
  const int counts[4] = {3, 9, 3, 3};
  for (int g = 0; g < 4; ++g) {
    const double std = std::sqrt(sum_sq[g] / (n * counts[g]));
    EXPECT_NEAR(std, expected[g], 0.05 * expected[g]) << "noise std of group " << g;
  }
}

TEST(Termination, EachConditionFiresAlone) {
  TerminationLimits<double> L;
  QuadrotorState<double> s;
  EXPECT_EQ(check_termination(L, s), Termination::kNone);
  auto with = [&](auto change) {
    QuadrotorState<double> t;
    change(t);
    return check_termination(L, t);
  };
  EXPECT_EQ(with([](auto& t) { t.position_m[1] = 0.61; }), Termination::kPosition);
  EXPECT_EQ(with([](auto& t) { t.position_m[2] = -0.59; }), Termination::kNone);
  EXPECT_EQ(with([](auto& t) { t.linear_velocity_mps[0] = -50.5; }), Termination::kLinearVelocity);
  EXPECT_EQ(with([](auto& t) { t.angular_velocity_radps[2] = 50.5; }), Termination::kAngularVelocity);
  EXPECT_EQ(with([](auto& t) { t.position_error_integral = 0.61; }), Termination::kPositionErrorIntegral);
  EXPECT_EQ(with([](auto& t) { t.position_error_integral = 0.59; }), Termination::kNone);
  EXPECT_EQ(with([](auto& t) { t.orientation_error_integral = 50.1; }), Termination::kOrientationErrorIntegral);
  EXPECT_EQ(with([](auto& t) { t.position_m[0] = std::nan(""); }), Termination::kPosition);
  L.error_integral_termination = false;
  EXPECT_EQ(with([](auto& t) { t.position_error_integral = 10; }), Termination::kNone)
      << "integrals must not terminate with error-integral termination off";
}

TEST(Termination, TruncationIsNotTermination) {
  auto P = default_parameters();
  P.termination.error_integral_termination = false;
  QuadrotorEnvironment<double> env(P);
  env.reset_to(hover_state(P), Disturbance<double>{}, 0.0);
  StepOutcome<double> out;
  for (std::uint32_t t = 1; t <= 500; ++t) {
    out = env.step(hover_action(P));
    if (t < 500) {
      ASSERT_FALSE(out.done()) << "episode ended early at step " << t;
    }
  }
  EXPECT_TRUE(out.truncated) << "step 500 must truncate";
  EXPECT_FALSE(out.terminated()) << "truncation reported as termination: " << termination_name(out.termination);
  EXPECT_DOUBLE_EQ(out.reward, 1.0);
}

TEST(Termination, FallingTerminatesWithRewardSetting) {
  auto P = default_parameters();
  QuadrotorEnvironment<double> env(P);
  env.reset_to(QuadrotorState<double>{}, Disturbance<double>{}, -1.0);
  StepOutcome<double> out;
  std::uint32_t t = 0;
  do {
    out = env.step({-1, -1, -1, -1});
    ++t;
  } while (!out.done() && t < 1000);
  // Free fall from rest: |z| > 0.6 m after sqrt(2 * 0.6 / 9.81) = 0.35 s.
  EXPECT_EQ(out.termination, Termination::kPosition);
  EXPECT_EQ(t, 35u) << "steps until the fall leaves the box";
  EXPECT_DOUBLE_EQ(out.reward, 1.0) << "paper: constant reward also on termination";
  P.zero_reward_on_termination = true;
  QuadrotorEnvironment<double> reference_style(P);
  reference_style.reset_to(QuadrotorState<double>{}, Disturbance<double>{}, -1.0);
  do out = reference_style.step({-1, -1, -1, -1});
  while (!out.done());
  EXPECT_DOUBLE_EQ(out.reward, 0.0) << "reference: zero reward on the terminating transition";
}

// Holds the vehicle at a constant offset (exact hover, no disturbance) and compares the
// integrals with the analytic ||p|| t, ||p||^2 t and angle * t.
TEST(ErrorIntegral, ConstantOffsetMatchesAnalyticValue) {
  for (auto integrand : {ErrorIntegrand::kNorm, ErrorIntegrand::kSquaredNorm}) {
    auto P = default_parameters();
    P.dynamics.position_integrand = integrand;
    P.termination.error_integral_termination = false;
    P.dynamics.gravity_mps2 = 0;  // no forces at all: the offset and attitude stay exactly constant
    QuadrotorEnvironment<double> env(P);
    QuadrotorState<double> s;
    s.position_m = {0.3, -0.4, 0.0};  // ||p|| = 0.5
    const double angle = 0.4;
    s.orientation = {std::cos(angle / 2), std::sin(angle / 2), 0, 0};
    env.reset_to(s, Disturbance<double>{}, -1.0);
    for (int t = 0; t < 200; ++t) env.step({-1, -1, -1, -1});
    const double time = 200 * 0.01;
    const double expected_p = integrand == ErrorIntegrand::kNorm ? 0.5 * time : 0.25 * time;
    EXPECT_NEAR(env.state().position_error_integral, expected_p, 1e-6)
        << (integrand == ErrorIntegrand::kNorm ? "NORM" : "SQUARED_NORM") << " position integral";
    EXPECT_NEAR(env.state().orientation_error_integral, angle * time, 1e-6) << "orientation integral";
  }
}

// With a grace period of N steps both integrals stay 0 through step N and then grow as
// ||p|| (t - N dt) and angle (t - N dt): the same constant offset as above. A threshold the
// integral passes at step 60 without grace is passed N steps later with it.
TEST(ErrorIntegral, GracePeriodStartsTheIntegralsLater) {
  auto P = default_parameters();
  P.dynamics.gravity_mps2 = 0;
  P.termination.error_integral_grace_steps = 50;
  P.termination.position_error_integral_threshold = 0.3025;  // 0.5 m offset: passed at 0.61 s
  QuadrotorState<double> s;
  s.position_m = {0.3, -0.4, 0.0};
  const double angle = 0.4;
  s.orientation = {std::cos(angle / 2), std::sin(angle / 2), 0, 0};
  auto steps_until_termination = [&](std::uint32_t grace) {
    auto Q = P;
    Q.termination.error_integral_grace_steps = grace;
    QuadrotorEnvironment<double> env(Q);
    env.reset_to(s, Disturbance<double>{}, -1.0);
    for (int t = 1; t <= 400; ++t) {
      const auto out = env.step({-1, -1, -1, -1});
      if (t <= static_cast<int>(grace)) {
        EXPECT_EQ(env.state().position_error_integral, 0.0) << "position integral at step " << t << " of the grace";
        EXPECT_EQ(env.state().orientation_error_integral, 0.0) << "orientation integral at step " << t;
      } else if (t == static_cast<int>(grace) + 20) {
        EXPECT_NEAR(env.state().position_error_integral, 0.5 * 20 * 0.01, 1e-6) << "20 steps after the grace";
        EXPECT_NEAR(env.state().orientation_error_integral, angle * 20 * 0.01, 1e-6) << "20 steps after the grace";
      }
      if (out.terminated()) {
        EXPECT_EQ(out.termination, Termination::kPositionErrorIntegral);
        return t;
      }
    }
    return -1;
  };
  const int without = steps_until_termination(0), with = steps_until_termination(50);
  EXPECT_EQ(without, 61) << "0.5 m * 0.61 s passes 0.3025 m s";
  EXPECT_EQ(with, without + 50) << "terminating step with a 50-step grace";
}

TEST(InitialState, BoundsHoverFractionAndDeterminism) {
  const InitialStateDistribution<double> D;
  Rng rng(42);
  int hover = 0;
  const int n = 100000;
  for (int k = 0; k < n; ++k) {
    const auto s = sample_initial_state(D, rng, false);
    const bool is_hover = s.position_m == std::array<double, 3>{} && s.linear_velocity_mps == std::array<double, 3>{} &&
                          s.angular_velocity_radps == std::array<double, 3>{} && s.orientation[0] == 1.0;
    hover += is_hover;
    for (int i = 0; i < 3; ++i) {
      ASSERT_LE(std::abs(s.position_m[i]), 0.2) << "position axis " << i << " sample " << k;
      ASSERT_LE(std::abs(s.linear_velocity_mps[i]), 1.0) << "velocity axis " << i << " sample " << k;
      ASSERT_LE(std::abs(s.angular_velocity_radps[i]), 1.0) << "angular velocity axis " << i << " sample " << k;
    }
    ASSERT_LE(rotation_angle(s.orientation), std::numbers::pi / 4 + 1e-12) << "orientation angle, sample " << k;
    const auto& q = s.orientation;
    ASSERT_NEAR(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3], 1.0, 1e-12);
    for (double u : s.motor_throttle) ASSERT_EQ(u, 0.5);
  }
  EXPECT_NEAR(static_cast<double>(hover) / n, 0.1, 0.01) << "hover-start fraction";

  Rng evaluation_rng(42);
  for (int k = 0; k < 10000; ++k)
    ASSERT_NE(sample_initial_state(D, evaluation_rng, true).position_m[0], 0.0) << "evaluation must not hover-start";

  Rng a(7), b(7);
  for (int k = 0; k < 100; ++k) {
    const auto sa = sample_initial_state(D, a, false), sb = sample_initial_state(D, b, false);
    for (std::size_t i = 0; i < QuadrotorState<double>::kSize; ++i)
      ASSERT_EQ(sa.data()[i], sb.data()[i]) << "same seed gave different states at sample " << k;
  }
}

TEST(InitialState, OrientationsCoverTheAngleRange) {
  const InitialStateDistribution<double> D;
  Rng rng(5);
  double largest = 0;
  for (int k = 0; k < 2000; ++k) largest = std::max(largest, rotation_angle(sample_initial_state(D, rng, true).orientation));
  EXPECT_GT(largest, 0.95 * std::numbers::pi / 4) << "largest sampled rotation angle";
}

TEST(Disturbance, SampledPerEpisodeWithConfiguredStd) {
  auto P = default_parameters();
  QuadrotorEnvironment<double> env(P);
  Rng rng(11);
  double sum_sq_force = 0, sum_sq_torque_z = 0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    env.reset(rng);
    sum_sq_force += env.disturbance().force_n[0] * env.disturbance().force_n[0];
    sum_sq_torque_z += env.disturbance().torque_nm[2] * env.disturbance().torque_nm[2];
  }
  EXPECT_NEAR(std::sqrt(sum_sq_force / n), 0.0132435, 0.03 * 0.0132435) << "force std [N]";
  EXPECT_NEAR(std::sqrt(sum_sq_torque_z / n), 2.6487e-7, 0.03 * 2.6487e-7) << "torque z std [N m]";
  // Held constant over the episode.
  const auto d = env.disturbance();
  for (int t = 0; t < 10; ++t) env.step(hover_action(P));
  EXPECT_EQ(env.disturbance().force_n, d.force_n);
}

// Dynamics randomization (config DynamicsRandomizationConfig): per training episode each factor
// is uniform in its range and scales the airframe; the initial throttle is uniform in its range
// with the action history at 2u - 1; evaluation episodes and a configuration without it keep the
// airframe and draw the same random numbers as the paper's environment.
config::EnvironmentConfig randomized_config() {
  config::EnvironmentConfig e;
  auto* r = e.mutable_dynamics_randomization();
  r->set_mass_scale_min(0.9);
  r->set_mass_scale_max(1.3);
  r->set_thrust_scale_min(0.6);
  r->set_thrust_scale_max(1.1);
  r->set_motor_rising_time_constant_scale_min(0.7);
  r->set_motor_rising_time_constant_scale_max(1.3);
  r->set_motor_falling_time_constant_scale_min(1.0);
  r->set_motor_falling_time_constant_scale_max(4.0);
  r->set_inertia_scale_min(0.8);
  r->set_inertia_scale_max(1.2);
  r->set_initial_throttle_min(0.4);
  r->set_initial_throttle_max(0.9);
  return e;
}

TEST(DynamicsRandomization, FactorsAreUniformInTheirRangesAndScaleTheAirframe) {
  const auto config = randomized_config();
  const auto P = environment_parameters<double>(config);
  ASSERT_TRUE(P.randomization.enabled());
  QuadrotorEnvironment<double> env(P);
  Rng rng(3);
  const int n = 4000;
  const auto& R = config.dynamics_randomization();
  const std::array<std::array<double, 2>, 6> ranges{{{R.mass_scale_min(), R.mass_scale_max()},
                                                     {R.thrust_scale_min(), R.thrust_scale_max()},
                                                     {R.motor_rising_time_constant_scale_min(), R.motor_rising_time_constant_scale_max()},
                                                     {R.motor_falling_time_constant_scale_min(), R.motor_falling_time_constant_scale_max()},
                                                     {R.inertia_scale_min(), R.inertia_scale_max()},
                                                     {R.initial_throttle_min(), R.initial_throttle_max()}}};
  const char* names[6] = {"mass", "thrust", "rising T", "falling T", "inertia", "initial throttle"};
  std::array<double, 6> sum{}, sum_sq{};
  for (int k = 0; k < n; ++k) {
    env.reset(rng);
    const auto& f = env.dynamics_sample();
    const auto& d = env.dynamics();
    EXPECT_DOUBLE_EQ(d.mass_kg, P.dynamics.mass_kg * f.mass_scale);
    EXPECT_DOUBLE_EQ(d.thrust_coefficients_n[2], P.dynamics.thrust_coefficients_n[2] * f.thrust_scale);
    EXPECT_DOUBLE_EQ(d.motor_time_constant_s, P.dynamics.motor_time_constant_s * f.motor_rising_time_constant_scale);
    EXPECT_DOUBLE_EQ(d.motor_falling_time_constant_s,
                     P.dynamics.motor_falling_time_constant_s * f.motor_falling_time_constant_scale);
    for (int i = 0; i < 3; ++i) {
      EXPECT_DOUBLE_EQ(d.inertia_kgm2[i], P.dynamics.inertia_kgm2[i] * f.inertia_scale);
      EXPECT_DOUBLE_EQ(d.inverse_inertia[i] * d.inertia_kgm2[i], 1.0);
    }
    const double u0 = env.state().motor_throttle[0];
    for (double u : env.state().motor_throttle) ASSERT_EQ(u, u0) << "one initial throttle for the four motors";
    EXPECT_NEAR(env.action_history().at(0)[0], 2 * u0 - 1, 1e-12) << "history at the initial throttle";
    const auto a = f.as_array();
    const std::array<double, 6> values{a[0], a[1], a[2], a[3], a[4], u0};
    for (int j = 0; j < 6; ++j) {
      ASSERT_GE(values[j], ranges[j][0]) << names[j];
      ASSERT_LE(values[j], ranges[j][1]) << names[j];
      sum[j] += values[j];
      sum_sq[j] += values[j] * values[j];
    }
  }
  for (int j = 0; j < 6; ++j) {
    // Uniform on [lo, hi]: mean (lo + hi) / 2, std (hi - lo) / sqrt(12).
    const double lo = ranges[j][0], hi = ranges[j][1];
    const double mean = sum[j] / n, std = std::sqrt(sum_sq[j] / n - mean * mean);
    EXPECT_NEAR(mean, (lo + hi) / 2, 0.03 * (hi - lo)) << names[j] << " mean";
    EXPECT_NEAR(std, (hi - lo) / std::sqrt(12.0), 0.03 * (hi - lo)) << names[j] << " std";
  }
}

TEST(DynamicsRandomization, TheSampledAirframeIsTheOneThatFlies) {
  // The hover throttle of the scaled airframe holds the vehicle; the configured airframe's does
  // not (heavier and weaker: it sinks).
  const auto P = environment_parameters<double>(randomized_config());
  QuadrotorEnvironment<double> env(P);
  env.set_dynamics_sample({1.3, 0.7, 1, 1, 1});
  const double hover = env.dynamics().hover_throttle();
  EXPECT_NEAR(hover, P.dynamics.hover_throttle() * std::sqrt(1.3 / 0.7), 1e-12) << "u_hover ~ sqrt(m / c2)";
  for (double u : {hover, P.dynamics.hover_throttle()}) {
    QuadrotorState<double> s;
    s.motor_throttle.fill(u);
    env.reset_to(s, Disturbance<double>{});
    const std::array<double, 4> a{2 * u - 1, 2 * u - 1, 2 * u - 1, 2 * u - 1};
    for (int t = 0; t < 100; ++t) env.step(a);
    if (u == hover)
      EXPECT_NEAR(env.state().position_m[2], 0.0, 1e-9) << "hovers at the sampled airframe's throttle";
    else
      EXPECT_LT(env.state().position_m[2], -0.5) << "the paper airframe's hover throttle sinks the heavier one";
  }
}

TEST(DynamicsRandomization, OffAndInEvaluationTheAirframeAndRandomStreamsStay) {
  const auto plain = default_parameters();
  EXPECT_FALSE(plain.randomization.enabled());
  auto randomized = environment_parameters<double>(randomized_config());
  QuadrotorEnvironment<double> a(plain), b(plain), evaluation(randomized);
  Rng ra(9), rb(9), re(9);
  for (int k = 0; k < 50; ++k) {
    a.reset(ra);
    evaluation.reset(re, /*evaluation=*/true);
    b.reset(rb, /*evaluation=*/true);
    EXPECT_EQ(a.dynamics_sample().as_array(), (DynamicsSample<double>{}.as_array()));
    EXPECT_EQ(evaluation.dynamics_sample().as_array(), (DynamicsSample<double>{}.as_array()))
        << "evaluation episodes never randomize";
    EXPECT_DOUBLE_EQ(evaluation.dynamics().mass_kg, randomized.dynamics.mass_kg);
    EXPECT_EQ(evaluation.state().motor_throttle[0], 0.5) << "evaluation starts at the configured throttle";
  }
  EXPECT_EQ(re.state().s, rb.state().s) << "an evaluation episode draws what it draws without randomization";
  // evaluation_parameters turns randomization off entirely.
  EXPECT_FALSE(evaluation_parameters<double>(randomized_config()).randomization.enabled());
}

}  // namespace
}  // namespace l2f
