// Crazyflie 2.x quadrotor dynamics: constant parameters, a plain state and a pure RK4 step.
//
// Shaped like MuJoCo's mj_step(model, data): QuadrotorParameters is never written during
// simulation, QuadrotorState is the whole integrated state, and step() is a pure function of
// (parameters, state, action, dt). Conventions (FACTS.md sections 1 and 8): world z up,
// quaternion w,x,y,z rotating body vectors into the world, position and linear velocity in the
// world frame, angular velocity in the body frame, motor state = normalized throttle in [0, 1]
// whose first-order lag is integrated inside the RK4 stages together with the rigid body and
// the error integrals.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

namespace l2f {

// What the position error integral integrates (paper equation 5 vs. reference code).
enum class ErrorIntegrand { kNorm, kSquaredNorm };

template <typename T>
struct QuadrotorParameters {
  T mass_kg = T(0.027);
  // Magnitude of gravity [m/s^2]; it acts along world -z.
  T gravity_mps2 = T(9.81);
  // Rotor positions in the body frame [m], x-configuration R0..R3 (FACTS section 1).
  std::array<std::array<T, 3>, 4> rotor_position_m{{{T(0.028), T(-0.028), T(0)},
                                                    {T(-0.028), T(-0.028), T(0)},
                                                    {T(-0.028), T(0.028), T(0)},
                                                    {T(0.028), T(0.028), T(0)}}};
  // Sign of each rotor's yaw torque about body +z.
  std::array<T, 4> rotor_yaw_direction{T(-1), T(1), T(-1), T(1)};
  // Thrust per rotor f = c[0] + c[1] u + c[2] u^2 [N].
  std::array<T, 3> thrust_coefficients_n{T(0), T(0), T(0.15)};
  // Yaw torque per newton of thrust [N m / N].
  T rotor_torque_constant_m = T(0.004665);
  // Diagonal inertia and its inverse [kg m^2], [1 / (kg m^2)].
  std::array<T, 3> inertia_kgm2{T(1.029e-5), T(1.105e-5), T(2.005e-5)};
  std::array<T, 3> inverse_inertia{T(1) / T(1.029e-5), T(1) / T(1.105e-5), T(1) / T(2.005e-5)};
  // Motor lag time constant while the throttle rises (u_cmd > u) [s].
  T motor_time_constant_s = T(0.072);
  // Motor lag time constant while the throttle falls (u_cmd < u) [s]; equal to the rising one
  // on the paper's airframe, about 4.5 times slower on FACTS section 10's.
  T motor_falling_time_constant_s = T(0.072);
  ErrorIntegrand position_integrand = ErrorIntegrand::kNorm;

  // Throttle at which the four rotors carry the weight: sqrt(m g / (4 c2)) for c0 = c1 = 0,
  // in general the positive root of c2 u^2 + c1 u + c0 = m g / 4.
  T hover_throttle() const {
    const T c0 = thrust_coefficients_n[0], c1 = thrust_coefficients_n[1], c2 = thrust_coefficients_n[2];
    const T per_rotor = mass_kg * gravity_mps2 / T(4);
    return (-c1 + std::sqrt(c1 * c1 - T(4) * c2 * (c0 - per_rotor))) / (T(2) * c2);
  }
};

// The paper's Crazyflie parameters (FACTS section 1).
template <typename T>
QuadrotorParameters<T> crazyflie_2024_parameters() {
  return QuadrotorParameters<T>{};
}

// The older parameter set of "Learning to Fly in Seconds" (FACTS section 1): thrust
// 3.16e-10 RPM^2 with RPM = 21702 u, so c2 = 3.16e-10 * 21702^2 N.
template <typename T>
QuadrotorParameters<T> crazyflie_legacy_parameters() {
  QuadrotorParameters<T> p;
  p.thrust_coefficients_n = {T(0), T(0), T(3.16e-10 * 21702.0 * 21702.0)};
  p.rotor_torque_constant_m = T(0.005964552);
  p.inertia_kgm2 = {T(3.85e-6), T(3.85e-6), T(5.9675e-6)};
  p.inverse_inertia = {T(1) / T(3.85e-6), T(1) / T(3.85e-6), T(1) / T(5.9675e-6)};
  p.motor_time_constant_s = T(0.15);
  p.motor_falling_time_constant_s = T(0.15);
  return p;
}

// The integrated state. Every member is T, so the struct is also a flat vector of kSize values
// for the integrator (checked below).
template <typename T>
struct QuadrotorState {
  static constexpr std::size_t kSize = 19;
  std::array<T, 3> position_m{};
  // Unit quaternion w, x, y, z rotating body-frame vectors into the world frame.
  std::array<T, 4> orientation{T(1), T(0), T(0), T(0)};
  std::array<T, 3> linear_velocity_mps{};
  std::array<T, 3> angular_velocity_radps{};
  // Normalized throttle of each rotor in [0, 1].
  std::array<T, 4> motor_throttle{};
  // Integral of ||p|| [m s] or ||p||^2 [m^2 s] (paper equation 5).
  T position_error_integral = T(0);
  // Integral of the rotation angle 2 acos(|q_w|) [rad s].
  T orientation_error_integral = T(0);

  T* data() { return position_m.data(); }
  const T* data() const { return position_m.data(); }
};

// Per-episode constant disturbance (not integrated).
template <typename T>
struct Disturbance {
  // World-frame force [N].
  std::array<T, 3> force_n{};
  // Body-frame torque [N m].
  std::array<T, 3> torque_nm{};
};

// Rotation matrix R(q), row-major, for the unit-quaternion formula (the reference's
// quaternion_to_rotation_matrix; inside RK4 stages q is slightly off unit and this exact
// formula is what the golden data was produced with).
template <typename T>
inline std::array<T, 9> rotation_matrix(const std::array<T, 4>& q) {
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  return {T(1) - T(2) * (y * y + z * z), T(2) * (x * y - w * z), T(2) * (x * z + w * y),
          T(2) * (x * y + w * z), T(1) - T(2) * (x * x + z * z), T(2) * (y * z - w * x),
          T(2) * (x * z - w * y), T(2) * (y * z + w * x), T(1) - T(2) * (x * x + y * y)};
}

// Rotation angle of q in [0, pi]: 2 acos(|q_w|) (q and -q are the same attitude).
template <typename T>
inline T rotation_angle(const std::array<T, 4>& q) {
  return T(2) * std::acos(std::min(std::abs(q[0]), T(1)));
}

// Time derivative of the whole state for a held throttle command u_cmd in [0, 1].
template <typename T>
inline QuadrotorState<T> derivative(const QuadrotorParameters<T>& P, const Disturbance<T>& d,
                                    const QuadrotorState<T>& s, const std::array<T, 4>& u_cmd) {
  QuadrotorState<T> ds;
  // Thrust and torques in the body frame from this stage's motor state.
  T thrust_total = T(0);
  T torque_x = T(0), torque_y = T(0), torque_z = T(0);
  for (int i = 0; i < 4; ++i) {
    const T u = s.motor_throttle[i];
    const T f = P.thrust_coefficients_n[0] + P.thrust_coefficients_n[1] * u + P.thrust_coefficients_n[2] * u * u;
    thrust_total += f;
    // r x (0, 0, f) = (r_y f, -r_x f, 0), plus the rotor's reaction torque about z.
    torque_x += P.rotor_position_m[i][1] * f;
    torque_y -= P.rotor_position_m[i][0] * f;
    torque_z += P.rotor_yaw_direction[i] * P.rotor_torque_constant_m * f;
  }
  const auto R = rotation_matrix(s.orientation);
  const T inv_m = T(1) / P.mass_kg;
  ds.position_m = s.linear_velocity_mps;
  ds.linear_velocity_mps = {R[2] * thrust_total * inv_m + d.force_n[0] * inv_m,
                            R[5] * thrust_total * inv_m + d.force_n[1] * inv_m,
                            R[8] * thrust_total * inv_m - P.gravity_mps2 + d.force_n[2] * inv_m};
  // Euler's equation w' = J^-1 (tau + tau_d - w x J w), J diagonal.
  const auto& w = s.angular_velocity_radps;
  const T Jw0 = P.inertia_kgm2[0] * w[0], Jw1 = P.inertia_kgm2[1] * w[1], Jw2 = P.inertia_kgm2[2] * w[2];
  ds.angular_velocity_radps = {
      P.inverse_inertia[0] * (torque_x + d.torque_nm[0] - (w[1] * Jw2 - w[2] * Jw1)),
      P.inverse_inertia[1] * (torque_y + d.torque_nm[1] - (w[2] * Jw0 - w[0] * Jw2)),
      P.inverse_inertia[2] * (torque_z + d.torque_nm[2] - (w[0] * Jw1 - w[1] * Jw0))};
  // q' = 0.5 q (x) (0, w), Hamilton product with the body-frame rate.
  const auto& q = s.orientation;
  ds.orientation = {T(0.5) * (-q[1] * w[0] - q[2] * w[1] - q[3] * w[2]),
                    T(0.5) * (q[0] * w[0] + q[2] * w[2] - q[3] * w[1]),
                    T(0.5) * (q[0] * w[1] - q[1] * w[2] + q[3] * w[0]),
                    T(0.5) * (q[0] * w[2] + q[1] * w[1] - q[2] * w[0])};
  // First-order lag whose time constant depends on the direction of the change (FACTS section
  // 10); chosen per rotor and per RK4 stage from that stage's motor state.
  const T inv_tau_rising = T(1) / P.motor_time_constant_s;
  const T inv_tau_falling = T(1) / P.motor_falling_time_constant_s;
  for (int i = 0; i < 4; ++i) {
    const T difference = u_cmd[i] - s.motor_throttle[i];
    ds.motor_throttle[i] = difference * (difference >= T(0) ? inv_tau_rising : inv_tau_falling);
  }
  // Paper equation 5, integrated with the rest of the state (correctly: the reference's RK4
  // arithmetic for these two scalars is wrong, FACTS section 3).
  const auto& p = s.position_m;
  const T p_squared = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
  ds.position_error_integral = P.position_integrand == ErrorIntegrand::kSquaredNorm ? p_squared : std::sqrt(p_squared);
  ds.orientation_error_integral = rotation_angle(q);
  return ds;
}

// out = a + h * b over the flat state.
template <typename T>
inline QuadrotorState<T> add_scaled(const QuadrotorState<T>& a, const QuadrotorState<T>& b, T h) {
  static_assert(sizeof(QuadrotorState<T>) == QuadrotorState<T>::kSize * sizeof(T), "state must be flat");
  QuadrotorState<T> out;
  const T* pa = a.data();
  const T* pb = b.data();
  T* po = out.data();
  for (std::size_t i = 0; i < QuadrotorState<T>::kSize; ++i) po[i] = pa[i] + h * pb[i];
  return out;
}

// Normalized action a in [-1, 1] (clamped) to throttle command (a + 1) / 2.
template <typename T>
inline std::array<T, 4> throttle_command(const std::array<T, 4>& action) {
  std::array<T, 4> u;
  for (int i = 0; i < 4; ++i) u[i] = (std::clamp(action[i], T(-1), T(1)) + T(1)) * T(0.5);
  return u;
}

// One classic RK4 step of dt_s with the throttle command held over the step, then the
// quaternion renormalized and the throttle clamped to [0, 1] (FACTS section 8).
template <typename T>
inline QuadrotorState<T> step(const QuadrotorParameters<T>& P, const Disturbance<T>& d, const QuadrotorState<T>& s,
                              const std::array<T, 4>& action, T dt_s) {
  const auto u_cmd = throttle_command(action);
  const auto k1 = derivative(P, d, s, u_cmd);
  const auto k2 = derivative(P, d, add_scaled(s, k1, dt_s / T(2)), u_cmd);
  const auto k3 = derivative(P, d, add_scaled(s, k2, dt_s / T(2)), u_cmd);
  const auto k4 = derivative(P, d, add_scaled(s, k3, dt_s), u_cmd);
  QuadrotorState<T> next;
  const T* x = s.data();
  const T *a = k1.data(), *b = k2.data(), *c = k3.data(), *e = k4.data();
  T* o = next.data();
  const T h6 = dt_s / T(6);
  for (std::size_t i = 0; i < QuadrotorState<T>::kSize; ++i) o[i] = x[i] + h6 * (a[i] + T(2) * (b[i] + c[i]) + e[i]);
  auto& q = next.orientation;
  const T inv_norm = T(1) / std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (auto& v : q) v *= inv_norm;
  for (auto& u : next.motor_throttle) u = std::clamp(u, T(0), T(1));
  return next;
}

}  // namespace l2f
