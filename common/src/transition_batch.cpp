// Bounds and physical checks of transitions (l2f/transition_batch.hpp).
#include "l2f/transition_batch.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"

namespace l2f {
namespace {

Rejection reject(std::string reason, std::string detail) { return Rejection{std::move(reason), std::move(detail)}; }

// A float as a log shows it ("1e+30", not forty digits).
std::string text(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.7g", v);
  return buffer;
}

// Noise margin of one observation element: ten standard deviations (a Gaussian draw beyond
// that has probability ~1e-23) plus float rounding.
double noise_margin(double std) { return 10 * std + 1e-5; }

// Largest thrust one rotor can give [N]: |c0 + c1 u + c2 u^2| over u in [0, 1].
double max_rotor_thrust_n(const QuadrotorParameters<double>& q) {
  const auto& c = q.thrust_coefficients_n;
  auto f = [&](double u) { return std::abs(c[0] + c[1] * u + c[2] * u * u); };
  double best = std::max(f(0), f(1));
  if (c[2] != 0) {
    const double vertex = -c[1] / (2 * c[2]);
    if (vertex > 0 && vertex < 1) best = std::max(best, f(vertex));
  }
  return best;
}

void fill_state(float* out, double position, double rotation, double velocity, double rate) {
  for (int i = 0; i < 3; ++i) out[i] = static_cast<float>(position);
  for (int i = 0; i < 9; ++i) out[3 + i] = static_cast<float>(rotation);
  for (int i = 0; i < 3; ++i) out[12 + i] = static_cast<float>(velocity);
  for (int i = 0; i < 3; ++i) out[15 + i] = static_cast<float>(rate);
}

// The first element of `values` beyond its bound, as a rejection naming it.
template <std::size_t N>
RejectionOr check_bounds(const std::array<float, N>& values, const std::array<float, N>& bounds, std::size_t index,
                         const char* field) {
  for (std::size_t i = 0; i < N; ++i)
    if (!(std::abs(values[i]) <= bounds[i]))
      return reject(reason::kOutOfBounds, "steps[" + std::to_string(index) + "]." + field + "[" + std::to_string(i) +
                                              "] = " + text(values[i]) + ", bound +-" + text(bounds[i]));
  return std::nullopt;
}

RejectionOr check_rotation(const std::array<float, 30>& critic, float tolerance, std::size_t index,
                           const char* field) {
  for (int row = 0; row < 3; ++row) {
    const float* r = &critic[static_cast<std::size_t>(layout::kCriticRotation + 3 * row)];
    const float squared = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if (!(std::abs(squared - 1.0f) <= tolerance))
      return reject(reason::kRotationNotUnit, "steps[" + std::to_string(index) + "]." + field + " rotation row " +
                                                  std::to_string(row) + " has squared norm " + text(squared));
  }
  return std::nullopt;
}

bool in_unit_range(float v) { return v >= -1.0f && v <= 1.0f; }

}  // namespace

TransitionBounds transition_bounds(const config::RunConfig& config) {
  const auto P = environment_parameters<double>(config.environment());
  const auto& L = P.termination;
  const auto& q = P.dynamics;
  TransitionBounds b;
  // A state the episode goes on from lies within the limits; a start state within the
  // initial ranges (which a config may set wider than the limits).
  const double position = std::max(L.position_limit_m, P.initial_state.position_range_m);
  const double velocity = std::max(L.linear_velocity_limit_mps, P.initial_state.linear_velocity_range_mps);
  const double rate = std::max(L.angular_velocity_limit_radps, P.initial_state.angular_velocity_range_radps);
  // One step past the limits: the largest acceleration the airframe can have (all rotors at
  // full thrust, gravity, a ten-sigma disturbance; gyroscopic coupling at the rate limit),
  // twice over for the change of state within the RK4 step.
  const double thrust = 4 * max_rotor_thrust_n(q);
  const double force = noise_margin(P.force_std_n) * std::sqrt(3.0);
  const double dv = 2 * P.dt_s * ((thrust + force) / q.mass_kg + q.gravity_mps2);
  double arm = 0;
  for (const auto& r : q.rotor_position_m) arm = std::max(arm, std::hypot(r[0], r[1]));
  const double torque[3] = {thrust * arm + noise_margin(P.torque_xy_std_nm),
                            thrust * arm + noise_margin(P.torque_xy_std_nm),
                            thrust * q.rotor_torque_constant_m + noise_margin(P.torque_z_std_nm)};
  const auto& J = q.inertia_kgm2;
  double dw = 0;
  for (int i = 0; i < 3; ++i) {
    const double coupling = std::abs(J[(i + 1) % 3] - J[(i + 2) % 3]) * rate * rate;
    dw = std::max(dw, 2 * P.dt_s * (torque[i] + coupling) / J[i]);
  }
  const double next_velocity = velocity + dv;
  const double next_position = position + P.dt_s * next_velocity;
  const double next_rate = rate + dw;
  constexpr double kUnit = 1 + 1e-3;  // rotation elements and motor commands, with float rounding

  fill_state(b.actor_state.data(), position + noise_margin(P.position_noise_std_m),
             kUnit + noise_margin(P.orientation_noise_std), velocity + noise_margin(P.linear_velocity_noise_std_mps),
             rate + noise_margin(P.angular_velocity_noise_std_radps));
  fill_state(b.next_actor_state.data(), next_position + noise_margin(P.position_noise_std_m),
             kUnit + noise_margin(P.orientation_noise_std),
             next_velocity + noise_margin(P.linear_velocity_noise_std_mps),
             next_rate + noise_margin(P.angular_velocity_noise_std_radps));
  // Error integrals: the integrand over the longest episode (position: |p| or |p|^2 with every
  // axis at its bound; orientation: the rotation angle, at most pi).
  const double episode_s = L.episode_step_limit * P.dt_s;
  const double p_norm = std::sqrt(3.0) * next_position;
  const double position_integral =
      episode_s * (q.position_integrand == ErrorIntegrand::kSquaredNorm ? p_norm * p_norm : p_norm) * 1.01 + 1e-3;
  const double orientation_integral = episode_s * std::numbers::pi * 1.01 + 1e-3;
  for (auto* critic : {&b.critic_observation, &b.next_critic_observation}) {
    const bool next = critic == &b.next_critic_observation;
    (*critic)[layout::kCriticPositionErrorIntegral] = static_cast<float>(position_integral);
    (*critic)[layout::kCriticOrientationErrorIntegral] = static_cast<float>(orientation_integral);
    // Noise-free, plus float rounding of the limit comparison.
    fill_state(critic->data() + layout::kCriticPosition, (next ? next_position : position) + 1e-5, kUnit,
               (next ? next_velocity : velocity) + 1e-5, (next ? next_rate : rate) + 1e-5);
    for (int i = 0; i < 3; ++i)
      (*critic)[static_cast<std::size_t>(layout::kCriticForce + i)] = static_cast<float>(noise_margin(P.force_std_n));
    (*critic)[layout::kCriticTorque + 0] = (*critic)[layout::kCriticTorque + 1] =
        static_cast<float>(noise_margin(P.torque_xy_std_nm));
    (*critic)[layout::kCriticTorque + 2] = static_cast<float>(noise_margin(P.torque_z_std_nm));
    for (int i = 0; i < 4; ++i) (*critic)[static_cast<std::size_t>(layout::kCriticMotors + i)] = kUnit;
  }
  b.reward = static_cast<float>(P.constant_reward);
  b.terminal_reward = P.zero_reward_on_termination ? 0.0f : b.reward;
  b.max_actors = config.service().max_actors();
  b.max_envs_per_actor = config.service().max_envs_per_actor();
  b.episode_step_limit = L.episode_step_limit;
  return b;
}

RejectionOr check_steps(const TransitionBounds& bounds, const TransitionBatchHeader& header,
                        std::span<const learner::StepRecord> steps) {
  if (header.actor_id >= bounds.max_actors)
    return reject(reason::kActorIdRange,
                  "actor_id " + std::to_string(header.actor_id) + ", at most " + std::to_string(bounds.max_actors - 1));
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const auto& s = steps[i];
    const std::string where = "steps[" + std::to_string(i) + "]";
    if (s.env_id >= bounds.max_envs_per_actor)
      return reject(reason::kEnvIdRange, where + ".env_id = " + std::to_string(s.env_id) + ", at most " +
                                             std::to_string(bounds.max_envs_per_actor - 1));
    if (s.terminated && s.truncated) return reject(reason::kInconsistentFlags, where + " is terminated and truncated");
    const bool last_step = s.step_in_episode + 1 == bounds.episode_step_limit;
    if (s.step_in_episode >= bounds.episode_step_limit || (s.truncated && !last_step) ||
        (last_step && !s.terminated && !s.truncated))
      return reject(reason::kStepInEpisodeRange,
                    where + ".step_in_episode = " + std::to_string(s.step_in_episode) + (s.truncated ? " (truncated)" : "") +
                        ", episode step limit " + std::to_string(bounds.episode_step_limit));
    if (!std::all_of(s.action.begin(), s.action.end(), in_unit_range) || !in_unit_range(s.initial_history_action))
      return reject(reason::kActionRange, where + " has an action or initial history action outside [-1, 1]");
    const float expected_reward = s.terminated ? bounds.terminal_reward : bounds.reward;
    if (s.reward != expected_reward)
      return reject(reason::kRewardNotConstant,
                    where + ".reward = " + text(s.reward) + ", the constant is " + text(expected_reward));
    if (auto r = check_bounds(s.actor_state, bounds.actor_state, i, "actor_state")) return r;
    if (auto r = check_bounds(s.critic_observation, bounds.critic_observation, i, "critic_observation")) return r;
    if (auto r = check_rotation(s.critic_observation, bounds.rotation_row_tolerance, i, "critic_observation"))
      return r;
    if (s.terminated || s.truncated) {
      if (auto r = check_bounds(s.next_actor_state, bounds.next_actor_state, i, "next_actor_state")) return r;
      if (auto r = check_bounds(s.next_critic_observation, bounds.next_critic_observation, i,
                                "next_critic_observation"))
        return r;
      if (auto r = check_rotation(s.next_critic_observation, bounds.rotation_row_tolerance, i,
                                  "next_critic_observation"))
        return r;
    }
  }
  return std::nullopt;
}

}  // namespace l2f
