#include "l2f/idl/transitions.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include "l2f/config.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/environment.hpp"
#include "wire_checks.hpp"

namespace l2f::idl {
namespace {

using detail::first_non_finite;
using detail::reject;

template <std::size_t N>
void copy_array(const std::array<float, N>& from, float (&to)[N]) {
  std::copy(from.begin(), from.end(), to);
}

template <std::size_t N>
void copy_array(const float (&from)[N], std::array<float, N>& to) {
  std::copy(std::begin(from), std::end(from), to.begin());
}

// Rejection for the first non-finite value of a float array field of step `index`.
template <std::size_t N>
RejectionOr check_finite(const float (&values)[N], std::size_t index, const char* field) {
  const std::size_t bad = first_non_finite(values, N);
  if (bad == N) return std::nullopt;
  return reject("non_finite", "steps[" + std::to_string(index) + "]." + field + "[" + std::to_string(bad) +
                                  "] = " + std::to_string(values[bad]));
}

RejectionOr check_step(const l2f_wire_TransitionStep& step, std::size_t index, std::uint32_t actor_id) {
  const std::string where = "steps[" + std::to_string(index) + "]";
  if (step.actor_id != actor_id)
    return reject("actor_id_mismatch", where + ".actor_id = " + std::to_string(step.actor_id) + ", batch actor_id = " +
                                           std::to_string(actor_id));
  if (auto r = check_finite(step.actor_state, index, "actor_state")) return r;
  if (auto r = check_finite(step.critic_observation, index, "critic_observation")) return r;
  if (auto r = check_finite(step.action, index, "action")) return r;
  if (!std::isfinite(step.reward)) return reject("non_finite", where + ".reward = " + std::to_string(step.reward));
  if (!std::isfinite(step.initial_history_action))
    return reject("non_finite", where + ".initial_history_action = " + std::to_string(step.initial_history_action));
  if (detail::malformed(step.final_observation))
    return reject("malformed_sequence", where + ".final_observation has a length but no buffer");
  const bool final_step = step.terminated || step.truncated;
  const std::uint32_t expected = final_step ? 1 : 0;
  if (step.final_observation._length != expected)
    return reject("final_observation_size", where + ".final_observation has " +
                                                std::to_string(step.final_observation._length) + " entries, expected " +
                                                std::to_string(expected) + (final_step ? " (final step)" : " (not final)"));
  if (final_step) {
    const auto& final_observation = step.final_observation._buffer[0];
    if (auto r = check_finite(final_observation.next_actor_state, index, "final_observation.next_actor_state")) return r;
    if (auto r = check_finite(final_observation.next_critic_observation, index,
                              "final_observation.next_critic_observation"))
      return r;
  }
  return std::nullopt;
}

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

void to_wire(const TransitionBatchHeader& header, std::span<const learner::StepRecord> steps,
             l2f_wire_TransitionBatch& wire) {
  if (steps.size() > kMaxStepsPerBatch)
    throw std::invalid_argument("transition batch of " + std::to_string(steps.size()) + " steps, at most " +
                                std::to_string(kMaxStepsPerBatch));
  dds::assign_string(wire.run_id, header.run_id);
  wire.actor_id = header.actor_id;
  wire.batch_sequence_number = header.batch_sequence_number;
  wire.policy_version = header.policy_version;
  wire.environment_hash = header.environment_hash;
  wire.actor_incarnation = header.actor_incarnation;
  auto* out = dds::resize_sequence(wire.steps, static_cast<std::uint32_t>(steps.size()));
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const auto& step = steps[i];
    auto& w = out[i];
    w.actor_id = step.actor_id;
    w.env_id = step.env_id;
    w.episode_id = step.episode_id;
    w.step_in_episode = step.step_in_episode;
    copy_array(step.actor_state, w.actor_state);
    copy_array(step.critic_observation, w.critic_observation);
    copy_array(step.action, w.action);
    w.reward = step.reward;
    w.terminated = step.terminated;
    w.truncated = step.truncated;
    w.initial_history_action = step.initial_history_action;
    if (step.terminated || step.truncated) {
      auto* final_observation = dds::resize_sequence(w.final_observation, 1);
      copy_array(step.next_actor_state, final_observation->next_actor_state);
      copy_array(step.next_critic_observation, final_observation->next_critic_observation);
    } else {
      w.final_observation._length = 0;
    }
  }
}

RejectionOr from_wire(const l2f_wire_TransitionBatch& wire, TransitionBatchHeader& header,
                      std::vector<learner::StepRecord>& steps) {
  if (wire.steps._length > kMaxStepsPerBatch)
    return reject("too_many_steps",
                  std::to_string(wire.steps._length) + " steps, at most " + std::to_string(kMaxStepsPerBatch));
  if (detail::malformed(wire.steps)) return reject("malformed_sequence", "steps has a length but no buffer");
  for (std::size_t i = 0; i < wire.steps._length; ++i)
    if (auto r = check_step(wire.steps._buffer[i], i, wire.actor_id)) return r;

  header.run_id = detail::string_or_empty(wire.run_id);
  header.actor_id = wire.actor_id;
  header.batch_sequence_number = wire.batch_sequence_number;
  header.policy_version = wire.policy_version;
  header.environment_hash = wire.environment_hash;
  header.actor_incarnation = wire.actor_incarnation;
  steps.resize(wire.steps._length);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const auto& w = wire.steps._buffer[i];
    auto& step = steps[i];
    step.actor_id = w.actor_id;
    step.env_id = w.env_id;
    step.episode_id = w.episode_id;
    step.step_in_episode = w.step_in_episode;
    copy_array(w.actor_state, step.actor_state);
    copy_array(w.critic_observation, step.critic_observation);
    copy_array(w.action, step.action);
    step.reward = w.reward;
    step.terminated = w.terminated;
    step.truncated = w.truncated;
    step.initial_history_action = w.initial_history_action;
    if (w.final_observation._length == 1) {
      copy_array(w.final_observation._buffer[0].next_actor_state, step.next_actor_state);
      copy_array(w.final_observation._buffer[0].next_critic_observation, step.next_critic_observation);
    } else {
      step.next_actor_state.fill(0);
      step.next_critic_observation.fill(0);
    }
  }
  return std::nullopt;
}

}  // namespace l2f::idl
