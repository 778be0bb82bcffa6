// Constant-reward quadrotor episodes: initial-state sampling, observations, termination and
// truncation (FACTS.md sections 2 and 3). Pure: no I/O, no clock, the RNG is an argument.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <numbers>
#include <vector>

#include "l2f/quadrotor.hpp"
#include "l2f/rng.hpp"

namespace l2f {

// Observation layout (FACTS section 2). Actor: p(3) R(9) v(3) w(3) action history (H x 4,
// oldest first). Critic: p_ei, q_ei, p(3) R(9) v(3) w(3) force(3) torque(3) motors in [-1, 1](4).
namespace layout {
inline constexpr int kPosition = 0;
inline constexpr int kRotation = 3;
inline constexpr int kLinearVelocity = 12;
inline constexpr int kAngularVelocity = 15;
inline constexpr int kActionHistory = 18;
// Values of the actor observation before the action history: the part that carries noise.
inline constexpr int kActorStateSize = 18;
inline constexpr int kActionSize = 4;
inline constexpr int kDefaultHistoryLength = 32;
inline constexpr int actor_observation_size(int history_length) { return kActorStateSize + kActionSize * history_length; }
inline constexpr int kActorObservationSize = actor_observation_size(kDefaultHistoryLength);  // 146

inline constexpr int kCriticPositionErrorIntegral = 0;
inline constexpr int kCriticOrientationErrorIntegral = 1;
inline constexpr int kCriticPosition = 2;
inline constexpr int kCriticRotation = 5;
inline constexpr int kCriticLinearVelocity = 14;
inline constexpr int kCriticAngularVelocity = 17;
inline constexpr int kCriticForce = 20;
inline constexpr int kCriticTorque = 23;
inline constexpr int kCriticMotors = 26;
inline constexpr int kCriticObservationSize = 30;
// The name flight controllers check before running a policy (policy snapshot).
inline constexpr const char* kActorObservationLayoutName = "l2f.actor.p_R_v_w_history32.v1";
}  // namespace layout

// Why an episode ended. kNone means it goes on (or was only truncated).
enum class Termination : std::uint8_t {
  kNone = 0,
  kPosition,
  kLinearVelocity,
  kAngularVelocity,
  kPositionErrorIntegral,
  kOrientationErrorIntegral,
};

const char* termination_name(Termination t);

// Every reason an episode terminates for, in Termination's order.
inline constexpr std::array<Termination, 5> kTerminationReasons{
    Termination::kPosition, Termination::kLinearVelocity, Termination::kAngularVelocity,
    Termination::kPositionErrorIntegral, Termination::kOrientationErrorIntegral};

template <typename T>
struct InitialStateDistribution {
  T hover_start_probability = T(0.1);
  T position_range_m = T(0.2);
  T max_orientation_angle_rad = T(std::numbers::pi / 4);
  T linear_velocity_range_mps = T(1);
  T angular_velocity_range_radps = T(1);
  T motor_throttle = T(0.5);
};

template <typename T>
struct TerminationLimits {
  T position_limit_m = T(0.6);
  T linear_velocity_limit_mps = T(50);
  T angular_velocity_limit_radps = T(50);
  bool error_integral_termination = true;
  T position_error_integral_threshold = T(0.6);
  T orientation_error_integral_threshold = T(50);
  std::uint32_t episode_step_limit = 500;
  // The error integrals stay 0 for this many steps of an episode (TerminationConfig
  // error_integral_grace_s; 0 in the paper).
  std::uint32_t error_integral_grace_steps = 0;
  // A training flight an error integral terminates goes on as a new episode from the state it
  // reached (TerminationConfig continue_after_error_integral_termination; false in the paper).
  bool continue_after_error_integral_termination = false;
};

// Per-episode dynamics randomization (config DynamicsRandomizationConfig): each factor is drawn
// uniformly in [min, max] at every training episode start and multiplies the airframe's value;
// the initial motor throttle is drawn in its own range. All ranges [1, 1] (and the throttle
// range empty) leave the airframe and the starts as they are and draw no random number.
template <typename T>
struct DynamicsRandomization {
  std::array<T, 2> mass_scale{T(1), T(1)};
  // Scales the whole thrust curve c0 + c1 u + c2 u^2 (and so the yaw torque).
  std::array<T, 2> thrust_scale{T(1), T(1)};
  std::array<T, 2> motor_rising_time_constant_scale{T(1), T(1)};
  std::array<T, 2> motor_falling_time_constant_scale{T(1), T(1)};
  // One factor for the three principal moments.
  std::array<T, 2> inertia_scale{T(1), T(1)};
  // Initial motor throttle u (the action history starts at 2u - 1); used when randomize_initial_throttle.
  bool randomize_initial_throttle = false;
  std::array<T, 2> initial_throttle{T(0.5), T(0.5)};

  bool enabled() const {
    for (const auto* r : {&mass_scale, &thrust_scale, &motor_rising_time_constant_scale,
                          &motor_falling_time_constant_scale, &inertia_scale})
      if ((*r)[0] != T(1) || (*r)[1] != T(1)) return true;
    return randomize_initial_throttle;
  }
};

// The factors one episode drew (all 1 without randomization).
template <typename T>
struct DynamicsSample {
  T mass_scale = T(1);
  T thrust_scale = T(1);
  T motor_rising_time_constant_scale = T(1);
  T motor_falling_time_constant_scale = T(1);
  T inertia_scale = T(1);
  static constexpr int kSize = 5;
  std::array<T, kSize> as_array() const {
    return {mass_scale, thrust_scale, motor_rising_time_constant_scale, motor_falling_time_constant_scale,
            inertia_scale};
  }
  static DynamicsSample from_array(const std::array<T, kSize>& a) { return {a[0], a[1], a[2], a[3], a[4]}; }
};

// The airframe `base` with the factors of `sample` applied.
template <typename T>
inline QuadrotorParameters<T> apply_sample(const QuadrotorParameters<T>& base, const DynamicsSample<T>& sample) {
  QuadrotorParameters<T> p = base;
  p.mass_kg *= sample.mass_scale;
  for (auto& c : p.thrust_coefficients_n) c *= sample.thrust_scale;
  p.motor_time_constant_s *= sample.motor_rising_time_constant_scale;
  p.motor_falling_time_constant_s *= sample.motor_falling_time_constant_scale;
  for (int i = 0; i < 3; ++i) {
    p.inertia_kgm2[i] *= sample.inertia_scale;
    p.inverse_inertia[i] = T(1) / p.inertia_kgm2[i];
  }
  return p;
}

// Everything that defines an episode; built from the config by environment_parameters().
template <typename T>
struct EnvironmentParameters {
  QuadrotorParameters<T> dynamics;
  T dt_s = T(0.01);
  T force_std_n = T(0.0132435);
  T torque_xy_std_nm = T(2.6487e-5);
  T torque_z_std_nm = T(2.6487e-7);
  T position_noise_std_m = T(0.001);
  T orientation_noise_std = T(0.001);
  T linear_velocity_noise_std_mps = T(0.002);
  T angular_velocity_noise_std_radps = T(0.002);
  InitialStateDistribution<T> initial_state;
  TerminationLimits<T> termination;
  T constant_reward = T(1);
  bool zero_reward_on_termination = false;
  int action_history_length = layout::kDefaultHistoryLength;
  DynamicsRandomization<T> randomization;

  int actor_observation_size() const { return layout::actor_observation_size(action_history_length); }
};

// Which limit the state exceeds, if any (FACTS section 3), checked in a fixed order.
template <typename T>
inline Termination check_termination(const TerminationLimits<T>& L, const QuadrotorState<T>& s) {
  for (int i = 0; i < 3; ++i)
    if (std::abs(s.position_m[i]) > L.position_limit_m) return Termination::kPosition;
  for (int i = 0; i < 3; ++i)
    if (std::abs(s.linear_velocity_mps[i]) > L.linear_velocity_limit_mps) return Termination::kLinearVelocity;
  for (int i = 0; i < 3; ++i)
    if (std::abs(s.angular_velocity_radps[i]) > L.angular_velocity_limit_radps) return Termination::kAngularVelocity;
  // NaN in any of the above compares false; treat a non-finite state as a position failure.
  if (!std::isfinite(s.position_m[0] + s.position_m[1] + s.position_m[2] + s.linear_velocity_mps[0] +
                     s.linear_velocity_mps[1] + s.linear_velocity_mps[2] + s.angular_velocity_radps[0] +
                     s.angular_velocity_radps[1] + s.angular_velocity_radps[2]))
    return Termination::kPosition;
  if (L.error_integral_termination) {
    if (s.position_error_integral > L.position_error_integral_threshold) return Termination::kPositionErrorIntegral;
    if (s.orientation_error_integral > L.orientation_error_integral_threshold)
      return Termination::kOrientationErrorIntegral;
  }
  return Termination::kNone;
}

// Which limit the state in a critic observation (layout::kCritic*) exceeds: why an episode whose
// final step carries that next observation terminated, for a learner that is told only that it
// did. kNone when it exceeds none (a step that claims a termination its state does not show).
template <typename T>
inline Termination termination_of_critic_observation(const TerminationLimits<T>& L, const T* critic_observation) {
  QuadrotorState<T> s;
  for (int i = 0; i < 3; ++i) {
    s.position_m[i] = critic_observation[layout::kCriticPosition + i];
    s.linear_velocity_mps[i] = critic_observation[layout::kCriticLinearVelocity + i];
    s.angular_velocity_radps[i] = critic_observation[layout::kCriticAngularVelocity + i];
  }
  s.position_error_integral = critic_observation[layout::kCriticPositionErrorIntegral];
  s.orientation_error_integral = critic_observation[layout::kCriticOrientationErrorIntegral];
  return check_termination(L, s);
}

// A uniformly random unit quaternion (Shoemake's method), w >= 0.
template <typename T>
inline std::array<T, 4> uniform_quaternion(Rng& rng) {
  const double u1 = rng.uniform01(), u2 = rng.uniform01(), u3 = rng.uniform01();
  const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  const double t2 = 2.0 * std::numbers::pi * u2, t3 = 2.0 * std::numbers::pi * u3;
  std::array<T, 4> q{T(b * std::cos(t3)), T(a * std::sin(t2)), T(a * std::cos(t2)), T(b * std::sin(t3))};
  if (q[0] < T(0))
    for (auto& v : q) v = -v;
  return q;
}

// FACTS section 3: with probability hover_start_probability (0 in evaluation) an exact hover
// start, otherwise uniform position, orientation on SO(3) within the angle limit, velocities.
template <typename T>
inline QuadrotorState<T> sample_initial_state(const InitialStateDistribution<T>& D, Rng& rng, bool evaluation) {
  QuadrotorState<T> s;
  s.motor_throttle.fill(D.motor_throttle);
  const bool hover = !evaluation && rng.uniform01() < static_cast<double>(D.hover_start_probability);
  if (hover) return s;
  for (auto& p : s.position_m) p = T(rng.uniform(-D.position_range_m, D.position_range_m));
  if (D.max_orientation_angle_rad > T(0)) {
    do {
      s.orientation = uniform_quaternion<T>(rng);
    } while (rotation_angle(s.orientation) > D.max_orientation_angle_rad);
  }
  for (auto& v : s.linear_velocity_mps) v = T(rng.uniform(-D.linear_velocity_range_mps, D.linear_velocity_range_mps));
  for (auto& w : s.angular_velocity_radps)
    w = T(rng.uniform(-D.angular_velocity_range_radps, D.angular_velocity_range_radps));
  return s;
}

// The last H actions, oldest first, stored twice in a 2H ring so the window is contiguous.
template <typename T>
class ActionHistory {
 public:
  explicit ActionHistory(int length = layout::kDefaultHistoryLength)
      : length_(length), buffer_(static_cast<std::size_t>(2 * length * layout::kActionSize)) {}

  int length() const { return length_; }
  void fill(T value) {
    std::fill(buffer_.begin(), buffer_.end(), value);
    head_ = 0;
  }
  // Appends the newest action; the oldest falls out.
  void push(const std::array<T, 4>& action) {
    T* a = &buffer_[static_cast<std::size_t>(head_ * layout::kActionSize)];
    T* b = &buffer_[static_cast<std::size_t>((head_ + length_) * layout::kActionSize)];
    for (int i = 0; i < 4; ++i) a[i] = b[i] = action[i];
    head_ = (head_ + 1) % length_;
  }
  // H x 4 values, oldest first.
  const T* window() const { return &buffer_[static_cast<std::size_t>(head_ * layout::kActionSize)]; }
  // Action k, k = 0 oldest, H - 1 newest.
  const T* at(int k) const { return window() + k * layout::kActionSize; }

 private:
  int length_;
  int head_ = 0;
  std::vector<T> buffer_;
};

template <typename T>
struct StepOutcome {
  T reward = T(0);
  Termination termination = Termination::kNone;
  // Time limit reached without termination (bootstrapped, not terminal).
  bool truncated = false;
  bool terminated() const { return termination != Termination::kNone; }
  bool done() const { return terminated() || truncated; }
};

// One quadrotor episode at a time: state, disturbance, action history and step count.
template <typename T>
class QuadrotorEnvironment {
 public:
  explicit QuadrotorEnvironment(const EnvironmentParameters<T>& params)
      : P_(params), dynamics_(params.dynamics), history_(params.action_history_length) {}

  const EnvironmentParameters<T>& parameters() const { return P_; }

  // Starts an episode from the sampler, with a freshly sampled constant disturbance.
  void reset(Rng& rng, bool evaluation = false) {
    Disturbance<T> d;
    for (auto& f : d.force_n) f = T(rng.normal(0.0, P_.force_std_n));
    d.torque_nm[0] = T(rng.normal(0.0, P_.torque_xy_std_nm));
    d.torque_nm[1] = T(rng.normal(0.0, P_.torque_xy_std_nm));
    d.torque_nm[2] = T(rng.normal(0.0, P_.torque_z_std_nm));
    QuadrotorState<T> start = sample_initial_state(P_.initial_state, rng, evaluation);
    // Randomization draws after the start, and only when on, so that the random streams of a
    // configuration without it are those of the paper's environment.
    DynamicsSample<T> sample;
    const auto& R = P_.randomization;
    if (!evaluation && R.enabled()) {
      const auto draw = [&rng](const std::array<T, 2>& range) { return T(rng.uniform(range[0], range[1])); };
      sample.mass_scale = draw(R.mass_scale);
      sample.thrust_scale = draw(R.thrust_scale);
      sample.motor_rising_time_constant_scale = draw(R.motor_rising_time_constant_scale);
      sample.motor_falling_time_constant_scale = draw(R.motor_falling_time_constant_scale);
      sample.inertia_scale = draw(R.inertia_scale);
      if (R.randomize_initial_throttle) start.motor_throttle.fill(draw(R.initial_throttle));
    }
    set_dynamics_sample(sample);
    reset_to(start, d);
  }

  // The episode's airframe: the configured one with `sample` applied (reset() draws it; a
  // restored episode sets it again). Kept across reset_to().
  void set_dynamics_sample(const DynamicsSample<T>& sample) {
    sample_ = sample;
    dynamics_ = apply_sample(P_.dynamics, sample);
  }
  const DynamicsSample<T>& dynamics_sample() const { return sample_; }
  const QuadrotorParameters<T>& dynamics() const { return dynamics_; }

  // Starts an episode from a given state; the history holds 2u - 1 of the mean throttle.
  void reset_to(const QuadrotorState<T>& state, const Disturbance<T>& disturbance) {
    T mean_throttle = T(0);
    for (T u : state.motor_throttle) mean_throttle += u / T(4);
    reset_to(state, disturbance, T(2) * mean_throttle - T(1));
  }
  void reset_to(const QuadrotorState<T>& state, const Disturbance<T>& disturbance, T history_action) {
    state_ = state;
    disturbance_ = disturbance;
    history_.fill(history_action);
    step_ = 0;
  }

  // Starts a new episode from the state the last one reached, with both error integrals at 0 and
  // the same disturbance and airframe (TerminationConfig continue_after_error_integral_termination).
  void continue_from_current_state() {
    QuadrotorState<T> s = state_;
    s.position_error_integral = T(0);
    s.orientation_error_integral = T(0);
    reset_to(s, disturbance_);
  }

  // Applies the normalized action for one dt and reports termination, truncation and reward.
  StepOutcome<T> step(const std::array<T, 4>& action) {
    state_ = l2f::step(dynamics_, disturbance_, state_, action, P_.dt_s);
    history_.push(action);
    ++step_;
    if (step_ <= P_.termination.error_integral_grace_steps) {
      state_.position_error_integral = T(0);
      state_.orientation_error_integral = T(0);
    }
    StepOutcome<T> out;
    out.termination = check_termination(P_.termination, state_);
    out.truncated = !out.terminated() && step_ >= P_.termination.episode_step_limit;
    out.reward = out.terminated() && P_.zero_reward_on_termination ? T(0) : P_.constant_reward;
    return out;
  }

  // The actor's observation with noise on p, R, v, w (FACTS section 2).
  void observe_actor(T* out, Rng& rng) const {
    observe_actor_clean(out);
    float noise[layout::kActorStateSize];
    rng.fill_normal(noise, layout::kActorStateSize);
    for (int i = 0; i < 3; ++i) out[layout::kPosition + i] += T(noise[layout::kPosition + i]) * P_.position_noise_std_m;
    for (int i = 0; i < 9; ++i) out[layout::kRotation + i] += T(noise[layout::kRotation + i]) * P_.orientation_noise_std;
    for (int i = 0; i < 3; ++i)
      out[layout::kLinearVelocity + i] += T(noise[layout::kLinearVelocity + i]) * P_.linear_velocity_noise_std_mps;
    for (int i = 0; i < 3; ++i)
      out[layout::kAngularVelocity + i] += T(noise[layout::kAngularVelocity + i]) * P_.angular_velocity_noise_std_radps;
  }

  // The actor's observation without noise.
  void observe_actor_clean(T* out) const {
    const auto R = rotation_matrix(state_.orientation);
    for (int i = 0; i < 3; ++i) out[layout::kPosition + i] = state_.position_m[i];
    for (int i = 0; i < 9; ++i) out[layout::kRotation + i] = R[i];
    for (int i = 0; i < 3; ++i) out[layout::kLinearVelocity + i] = state_.linear_velocity_mps[i];
    for (int i = 0; i < 3; ++i) out[layout::kAngularVelocity + i] = state_.angular_velocity_radps[i];
    std::memcpy(out + layout::kActionHistory, history_.window(),
                sizeof(T) * static_cast<std::size_t>(layout::kActionSize * history_.length()));
  }

  // The critic's privileged observation (30 values, no noise).
  void observe_critic(T* out) const {
    const auto R = rotation_matrix(state_.orientation);
    out[layout::kCriticPositionErrorIntegral] = state_.position_error_integral;
    out[layout::kCriticOrientationErrorIntegral] = state_.orientation_error_integral;
    for (int i = 0; i < 3; ++i) out[layout::kCriticPosition + i] = state_.position_m[i];
    for (int i = 0; i < 9; ++i) out[layout::kCriticRotation + i] = R[i];
    for (int i = 0; i < 3; ++i) out[layout::kCriticLinearVelocity + i] = state_.linear_velocity_mps[i];
    for (int i = 0; i < 3; ++i) out[layout::kCriticAngularVelocity + i] = state_.angular_velocity_radps[i];
    for (int i = 0; i < 3; ++i) out[layout::kCriticForce + i] = disturbance_.force_n[i];
    for (int i = 0; i < 3; ++i) out[layout::kCriticTorque + i] = disturbance_.torque_nm[i];
    for (int i = 0; i < 4; ++i) out[layout::kCriticMotors + i] = T(2) * state_.motor_throttle[i] - T(1);
  }

  // Replaces the action history with H x 4 values, oldest first (for restored episodes and for
  // controllers that switch to the policy mid-flight).
  void set_action_history(const T* oldest_first) {
    for (int k = 0; k < history_.length(); ++k) {
      const T* a = oldest_first + layout::kActionSize * k;
      history_.push({a[0], a[1], a[2], a[3]});
    }
  }

  // Restores an episode in progress exactly (checkpoints).
  void restore(const QuadrotorState<T>& state, const Disturbance<T>& disturbance, const T* history_oldest_first,
               std::uint32_t step_count) {
    state_ = state;
    disturbance_ = disturbance;
    history_.fill(T(0));
    set_action_history(history_oldest_first);
    step_ = step_count;
  }

  const QuadrotorState<T>& state() const { return state_; }
  const Disturbance<T>& disturbance() const { return disturbance_; }
  const ActionHistory<T>& action_history() const { return history_; }
  std::uint32_t step_count() const { return step_; }

 private:
  EnvironmentParameters<T> P_;
  QuadrotorParameters<T> dynamics_;
  DynamicsSample<T> sample_;
  QuadrotorState<T> state_;
  Disturbance<T> disturbance_;
  ActionHistory<T> history_;
  std::uint32_t step_ = 0;
};

}  // namespace l2f
