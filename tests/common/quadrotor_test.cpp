// Simulator tests: the reference's golden steps and rollouts, and physics against analytic results.
#include "l2f/quadrotor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"

namespace l2f {
namespace {

using json = nlohmann::json;

const json& golden() {
  static const json data = [] {
    std::ifstream in(std::string(L2F_TEST_DATA_DIR) + "/golden/reference-dynamics.json");
    return json::parse(in);
  }();
  return data;
}

QuadrotorState<double> state_from_json(const json& j) {
  QuadrotorState<double> s;
  for (int i = 0; i < 3; ++i) s.position_m[i] = j["position"][i];
  for (int i = 0; i < 4; ++i) s.orientation[i] = j["orientation_wxyz"][i];
  for (int i = 0; i < 3; ++i) s.linear_velocity_mps[i] = j["linear_velocity"][i];
  for (int i = 0; i < 3; ++i) s.angular_velocity_radps[i] = j["angular_velocity"][i];
  for (int i = 0; i < 4; ++i) s.motor_throttle[i] = j["motor"][i];
  return s;
}

std::array<double, 4> action_from_json(const json& j) { return {j[0], j[1], j[2], j[3]}; }

// Golden parameters: the file's own numbers, with J_inv as the reference read it.
QuadrotorParameters<double> golden_parameters() {
  const json& p = golden()["parameters"];
  QuadrotorParameters<double> P;
  P.mass_kg = p["mass"];
  P.gravity_mps2 = -static_cast<double>(p["gravity"][2]);
  for (int i = 0; i < 4; ++i) {
    for (int k = 0; k < 3; ++k) P.rotor_position_m[i][k] = p["rotor_positions"][i][k];
    P.rotor_yaw_direction[i] = p["rotor_torque_directions"][i][2];
  }
  for (int k = 0; k < 3; ++k) P.thrust_coefficients_n[k] = p["rotor_thrust_coefficients"][k];
  P.rotor_torque_constant_m = p["rotor_torque_constant"];
  for (int k = 0; k < 3; ++k) {
    P.inertia_kgm2[k] = p["J"][k][k];
    P.inverse_inertia[k] = p["J_inv"][k][k];
  }
  // The reference simulator has one time constant for rising and falling throttle.
  P.motor_time_constant_s = p["motor_time_constant"];
  P.motor_falling_time_constant_s = p["motor_time_constant"];
  return P;
}

// Largest absolute difference over the 17 dynamic values, with the name of the worst one.
struct Deviation {
  double value = 0;
  std::string where;
};
Deviation compare(const QuadrotorState<double>& a, const QuadrotorState<double>& b) {
  static const char* names[17] = {"p_x", "p_y", "p_z", "q_w", "q_x", "q_y", "q_z", "v_x", "v_y", "v_z",
                                  "w_x", "w_y", "w_z", "u_0", "u_1", "u_2", "u_3"};
  Deviation d;
  for (int i = 0; i < 17; ++i) {
    const double e = std::abs(a.data()[i] - b.data()[i]);
    if (e > d.value) d = {e, std::string(names[i]) + " ours " + std::to_string(a.data()[i]) + " reference " +
                                 std::to_string(b.data()[i])};
  }
  return d;
}

TEST(QuadrotorGolden, ParametersMatchTheDefaultConfig) {
  const auto P = environment_parameters<double>(config::EnvironmentConfig{}).dynamics;
  const auto G = golden_parameters();
  EXPECT_DOUBLE_EQ(P.mass_kg, G.mass_kg);
  EXPECT_DOUBLE_EQ(P.gravity_mps2, G.gravity_mps2);
  EXPECT_DOUBLE_EQ(P.thrust_coefficients_n[2], G.thrust_coefficients_n[2]);
  EXPECT_DOUBLE_EQ(P.rotor_torque_constant_m, G.rotor_torque_constant_m);
  EXPECT_DOUBLE_EQ(P.motor_time_constant_s, G.motor_time_constant_s);
  EXPECT_DOUBLE_EQ(P.motor_falling_time_constant_s, G.motor_falling_time_constant_s);
  for (int k = 0; k < 3; ++k) {
    EXPECT_DOUBLE_EQ(P.inertia_kgm2[k], G.inertia_kgm2[k]) << "axis " << k;
    EXPECT_NEAR(P.inverse_inertia[k], G.inverse_inertia[k], 1e-15 * G.inverse_inertia[k]) << "axis " << k;
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(P.rotor_yaw_direction[i], G.rotor_yaw_direction[i]) << "rotor " << i;
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(P.rotor_position_m[i][k], G.rotor_position_m[i][k]);
  }
  EXPECT_NEAR(P.hover_throttle(), golden()["parameters"]["exact_hover_throttle"].get<double>(), 1e-12);
}

TEST(QuadrotorGolden, EverySingleStepTo1e6) {
  const auto P = golden_parameters();
  const json& steps = golden()["single_step"];
  ASSERT_EQ(steps.size(), 200u);
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const auto next = step(P, Disturbance<double>{}, state_from_json(steps[k]["state"]),
                           action_from_json(steps[k]["action"]), 0.01);
    const auto d = compare(next, state_from_json(steps[k]["next_state"]));
    EXPECT_LT(d.value, 1e-6) << "single step " << k << ": " << d.where;
  }
}

TEST(QuadrotorGolden, EveryRolloutStateTo1e4) {
  const auto P = golden_parameters();
  const json& rollouts = golden()["rollouts"];
  ASSERT_EQ(rollouts.size(), 5u);
  for (std::size_t r = 0; r < rollouts.size(); ++r) {
    const json& states = rollouts[r]["states"];
    const json& actions = rollouts[r]["actions"];
    auto s = state_from_json(states[0]);
    for (std::size_t t = 0; t < actions.size(); ++t) {
      s = step(P, Disturbance<double>{}, s, action_from_json(actions[t]), 0.01);
      const auto d = compare(s, state_from_json(states[t + 1]));
      ASSERT_LT(d.value, 1e-4) << "rollout " << r << " state " << t + 1 << ": " << d.where;
    }
  }
}

TEST(QuadrotorGolden, ObservationsValueByValue) {
  const json& observations = golden()["observations"];
  const json& steps = golden()["single_step"];
  ASSERT_EQ(observations.size(), 5u);
  auto params = environment_parameters<double>(config::EnvironmentConfig{});
  params.dynamics = golden_parameters();
  const int n = static_cast<int>(steps.size());
  for (std::size_t k = 0; k < observations.size(); ++k) {
    const json& o = observations[k];
    const int index = o["single_step_index"];
    // The history before the step holds single_step[(index - 32 + j) mod 200].action, oldest
    // first; the environment's step then shifts it and appends the step's action.
    std::vector<double> before;
    for (int j = 0; j < layout::kDefaultHistoryLength; ++j)
      for (int c = 0; c < 4; ++c) before.push_back(steps[((index - 32 + j) % n + n) % n]["action"][c].get<double>());
    QuadrotorEnvironment<double> env(params);
    env.reset_to(state_from_json(steps[index]["state"]), Disturbance<double>{}, 0.0);
    env.set_action_history(before.data());
    env.step(action_from_json(steps[index]["action"]));

    std::vector<double> actor(static_cast<std::size_t>(layout::kActorObservationSize));
    env.observe_actor_clean(actor.data());
    const json& expected = o["observation"];
    ASSERT_EQ(expected.size(), actor.size());
    for (int i = 0; i < layout::kActorObservationSize; ++i)
      EXPECT_NEAR(actor[i], expected[i].get<double>(), 1e-6)
          << "actor observation " << k << " value " << i << ": ours " << actor[i] << " reference " << expected[i];
    std::vector<double> critic(static_cast<std::size_t>(layout::kCriticObservationSize));
    env.observe_critic(critic.data());
    const json& privileged = o["observation_privileged"];
    ASSERT_EQ(privileged.size(), critic.size());
    // The first two values carry the reference's integral bug (FACTS section 8): skipped.
    for (int i = 2; i < layout::kCriticObservationSize; ++i)
      EXPECT_NEAR(critic[i], privileged[i].get<double>(), 1e-6)
          << "critic observation " << k << " value " << i << ": ours " << critic[i] << " reference " << privileged[i];
  }
}

TEST(QuadrotorPhysics, HoverHoldsPositionWithin1mmFor5s) {
  const auto P = crazyflie_2024_parameters<double>();
  const double u = std::sqrt(P.mass_kg * P.gravity_mps2 / (4 * 0.15));
  EXPECT_NEAR(P.hover_throttle(), u, 1e-12);
  QuadrotorState<double> s;
  s.motor_throttle.fill(u);
  const std::array<double, 4> a{2 * u - 1, 2 * u - 1, 2 * u - 1, 2 * u - 1};
  double worst = 0;
  for (int t = 0; t < 500; ++t) {
    s = step(P, Disturbance<double>{}, s, a, 0.01);
    for (double p : s.position_m) worst = std::max(worst, std::abs(p));
  }
  EXPECT_LT(worst, 1e-3) << "largest position deviation [m] over 5 s of hover";
}

TEST(QuadrotorPhysics, FreeFallWithMotorsOff) {
  const auto P = crazyflie_2024_parameters<double>();
  QuadrotorState<double> s;  // motors at 0, commanded off
  const std::array<double, 4> off{-1, -1, -1, -1};
  for (int t = 1; t <= 300; ++t) {
    s = step(P, Disturbance<double>{}, s, off, 0.01);
    const double expected = -9.81 * 0.01 * t;
    EXPECT_NEAR(s.linear_velocity_mps[2], expected, 1e-6 * std::abs(expected)) << "v_z at t = " << 0.01 * t << " s";
  }
}

TEST(QuadrotorPhysics, MotorLagFollowsFirstOrderResponse) {
  const auto P = crazyflie_2024_parameters<double>();
  QuadrotorState<double> s;
  s.position_m = {0, 0, 0};
  // Step from 0 to a command of 0.8: u(t) = 0.8 (1 - exp(-t / T)).
  const double step_size = 0.8;
  const std::array<double, 4> a{2 * step_size - 1, 2 * step_size - 1, 2 * step_size - 1, 2 * step_size - 1};
  for (int t = 1; t <= 100; ++t) {
    s = step(P, Disturbance<double>{}, s, a, 0.01);
    const double expected = step_size * (1 - std::exp(-0.01 * t / P.motor_time_constant_s));
    for (int i = 0; i < 4; ++i)
      EXPECT_NEAR(s.motor_throttle[i], expected, 1e-3 * step_size) << "motor " << i << " at step " << t;
  }
}

// FACTS section 10's motor model: the time constant follows the sign of u_cmd - u. A step up
// from 0 to 0.9 follows 0.9 (1 - exp(-t / T_rise)), then a step down to 0.1 follows
// 0.1 + (u_peak - 0.1) exp(-t / T_fall); each phase is checked against its own exponential, so
// a model that used one constant for both (or swapped them) fails by far more than RK4's error.
TEST(QuadrotorPhysics, MotorLagRisesAndFallsWithTheirOwnTimeConstants) {
  auto P = crazyflie_2024_parameters<double>();
  P.motor_time_constant_s = 0.0554545;
  P.motor_falling_time_constant_s = 0.2493939;
  const double dt = 0.01, up = 0.9, down = 0.1;
  QuadrotorState<double> s;
  s.position_m = {0, 0, 0};
  const auto command = [](double u) { return std::array<double, 4>{2 * u - 1, 2 * u - 1, 2 * u - 1, 2 * u - 1}; };
  for (int t = 1; t <= 30; ++t) {
    s = step(P, Disturbance<double>{}, s, command(up), dt);
    const double expected = up * (1 - std::exp(-dt * t / P.motor_time_constant_s));
    for (int i = 0; i < 4; ++i)
      ASSERT_NEAR(s.motor_throttle[i], expected, 1e-5) << "rising, motor " << i << " at step " << t;
  }
  const double peak = s.motor_throttle[0];
  for (int t = 1; t <= 100; ++t) {
    s = step(P, Disturbance<double>{}, s, command(down), dt);
    const double expected = down + (peak - down) * std::exp(-dt * t / P.motor_falling_time_constant_s);
    for (int i = 0; i < 4; ++i)
      ASSERT_NEAR(s.motor_throttle[i], expected, 1e-5) << "falling, motor " << i << " at step " << t;
  }
  // After 1 s of falling the slow constant leaves 1.8% of the drop; the rising one would leave
  // 1.5e-8 of it.
  EXPECT_GT(s.motor_throttle[0] - down, 0.01 * (peak - down));
}

// Angular acceleration from rest for a throttle pattern, after one short step.
std::array<double, 3> angular_response(const std::array<double, 4>& throttle) {
  const auto P = crazyflie_2024_parameters<double>();
  QuadrotorState<double> s;
  s.motor_throttle = throttle;
  std::array<double, 4> a;
  for (int i = 0; i < 4; ++i) a[i] = 2 * throttle[i] - 1;
  const auto d = derivative(P, Disturbance<double>{}, s, throttle_command(a));
  return d.angular_velocity_radps;
}

TEST(QuadrotorPhysics, TorqueSignsFollowRotorLayout) {
  const double lo = 0.6, hi = 0.7;
  // Rotors 1 and 3 spin with +z yaw torque (FACTS section 1): more thrust there yaws positively.
  EXPECT_GT(angular_response({lo, hi, lo, hi})[2], 0) << "yaw acceleration with more thrust on R1, R3";
  EXPECT_LT(angular_response({hi, lo, hi, lo})[2], 0) << "yaw acceleration with more thrust on R0, R2";
  // Rotors at +y (R2, R3) pushing harder roll about +x (r x f = (r_y f, ...)).
  EXPECT_GT(angular_response({lo, lo, hi, hi})[0], 0) << "roll acceleration with more thrust on +y rotors";
  EXPECT_LT(angular_response({hi, hi, lo, lo})[0], 0) << "roll acceleration with more thrust on -y rotors";
  // Rotors at +x (R0, R3) pushing harder pitch about -y.
  EXPECT_LT(angular_response({hi, lo, lo, hi})[1], 0) << "pitch acceleration with more thrust on +x rotors";
  EXPECT_GT(angular_response({lo, hi, hi, lo})[1], 0) << "pitch acceleration with more thrust on -x rotors";
  // Equal thrust: no angular acceleration.
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(angular_response({hi, hi, hi, hi})[k], 0, 1e-9) << "axis " << k;
}

// A smooth manoeuvre for the convergence test: tilted, spinning, with a varying thrust pattern.
QuadrotorState<double> integrate(double dt, double duration_s) {
  const auto P = crazyflie_2024_parameters<double>();
  QuadrotorState<double> s;
  s.orientation = {std::cos(0.2), std::sin(0.2), 0, 0};
  s.angular_velocity_radps = {0.5, -0.3, 0.8};
  s.linear_velocity_mps = {0.2, 0.1, -0.1};
  s.motor_throttle.fill(0.66);
  const std::array<double, 4> a{0.34, 0.30, 0.34, 0.31};
  const int n = static_cast<int>(std::lround(duration_s / dt));
  for (int t = 0; t < n; ++t) s = step(P, Disturbance<double>{}, s, a, dt);
  return s;
}

TEST(QuadrotorPhysics, Rk4IsFourthOrder) {
  const double duration = 0.32;
  const auto reference = integrate(0.01 / 64, duration);
  const auto coarse = integrate(0.01, duration);
  const auto fine = integrate(0.005, duration);
  // Quaternion renormalization and motor clamping are not in play: compare the smooth values.
  double e_coarse = 0, e_fine = 0;
  for (int i = 0; i < 17; ++i) {
    e_coarse = std::max(e_coarse, std::abs(coarse.data()[i] - reference.data()[i]));
    e_fine = std::max(e_fine, std::abs(fine.data()[i] - reference.data()[i]));
  }
  const double ratio = e_coarse / e_fine;
  EXPECT_GT(ratio, 12.0) << "error(dt) = " << e_coarse << ", error(dt/2) = " << e_fine;
  EXPECT_LT(ratio, 20.0) << "error(dt) = " << e_coarse << ", error(dt/2) = " << e_fine;
}

TEST(QuadrotorPhysics, QuaternionStaysUnitWhileTumbling) {
  auto P = crazyflie_2024_parameters<double>();
  P.gravity_mps2 = 0;  // keeps the vehicle near the origin; the attitude is what is tested
  QuadrotorState<double> s;
  s.angular_velocity_radps = {3.0, -2.0, 5.0};
  s.motor_throttle.fill(0.3);
  const std::array<double, 4> a{-0.5, -0.3, -0.45, -0.35};
  double worst = 0;
  for (int t = 0; t < 100000; ++t) {
    s = step(P, Disturbance<double>{}, s, a, 0.01);
    const auto& q = s.orientation;
    worst = std::max(worst, std::abs(1 - std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])));
  }
  EXPECT_LT(worst, 1e-6) << "largest |1 - |q|| over 100,000 steps";
}

TEST(QuadrotorPhysics, LegacyPresetDiffers) {
  const auto legacy = crazyflie_legacy_parameters<double>();
  EXPECT_NEAR(legacy.motor_time_constant_s, 0.15, 1e-15);
  EXPECT_NEAR(legacy.thrust_coefficients_n[2], 3.16e-10 * 21702.0 * 21702.0, 1e-12);
  config::EnvironmentConfig e;
  e.mutable_dynamics()->set_preset(config::CRAZYFLIE_LEGACY);
  const auto P = environment_parameters<double>(e).dynamics;
  EXPECT_NEAR(P.inertia_kgm2[0], 3.85e-6, 1e-18);
  EXPECT_NEAR(P.rotor_torque_constant_m, 0.005964552, 1e-15);
}

}  // namespace
}  // namespace l2f
