// Geometric hover and tracking controller on the actor observation (FACTS.md section 2 layout).
#include "l2f/evaluator/geometric_controller.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "l2f/environment.hpp"

namespace l2f::evaluator {
namespace {

// Normalized throttle whose thrust is f: the positive root of c2 u^2 + c1 u + c0 = f in [0, 1].
float throttle_for_thrust(const QuadrotorParameters<float>& P, float f) {
  const float c0 = P.thrust_coefficients_n[0], c1 = P.thrust_coefficients_n[1], c2 = P.thrust_coefficients_n[2];
  float u = 0;
  if (c2 > 0) {
    const float disc = std::max(0.0f, c1 * c1 - 4 * c2 * (c0 - f));
    u = (-c1 + std::sqrt(disc)) / (2 * c2);
  } else if (c1 > 0) {
    u = (f - c0) / c1;
  }
  return std::clamp(u, 0.0f, 1.0f);
}

}  // namespace

BatchPolicy geometric_controller(const QuadrotorParameters<float>& P, const GeometricControllerGains& gains) {
  // Rotor thrusts f from total thrust and body torques: [F, tau_x, tau_y, tau_z] = A f with the
  // same torque arms as the simulator's derivative() (r x (0, 0, f) and the yaw reaction).
  Eigen::Matrix4f A;
  for (int i = 0; i < 4; ++i) {
    A(0, i) = 1;
    A(1, i) = P.rotor_position_m[static_cast<std::size_t>(i)][1];
    A(2, i) = -P.rotor_position_m[static_cast<std::size_t>(i)][0];
    A(3, i) = P.rotor_yaw_direction[static_cast<std::size_t>(i)] * P.rotor_torque_constant_m;
  }
  const Eigen::Matrix4f mixer = A.inverse();
  return [P, gains, mixer](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    const float g = P.gravity_mps2;
    // Rotor thrust at throttle 0 and 1 (the range torque-priority mixing fits into).
    const float f_min = P.thrust_coefficients_n[0], f_max = f_min + P.thrust_coefficients_n[1] + P.thrust_coefficients_n[2];
    const float max_horizontal = g * std::tan(gains.max_tilt_rad);
    const Eigen::Vector3f J(P.inertia_kgm2[0], P.inertia_kgm2[1], P.inertia_kgm2[2]);
    actions.resize(layout::kActionSize, obs.cols());
    for (Eigen::Index c = 0; c < obs.cols(); ++c) {
      const auto o = obs.col(c);
      const Eigen::Vector3f p = o.segment<3>(layout::kPosition);
      const Eigen::Vector3f v = o.segment<3>(layout::kLinearVelocity);
      const Eigen::Vector3f w = o.segment<3>(layout::kAngularVelocity);
      Eigen::Matrix3f R;
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) R(r, k) = o(layout::kRotation + 3 * r + k);

      Eigen::Vector3f a = -gains.position_gain * p - gains.velocity_gain * v;
      const float horizontal = std::hypot(a.x(), a.y());
      if (horizontal > max_horizontal) a.head<2>() *= max_horizontal / horizontal;
      a.z() = std::max(a.z() + g, 0.2f * g);

      const Eigen::Vector3f b3 = R.col(2);
      const float thrust = std::max(0.0f, P.mass_kg * a.dot(b3));
      const Eigen::Vector3f b3d = a.normalized();
      const Eigen::Vector3f b2d = b3d.cross(Eigen::Vector3f::UnitX()).normalized();
      Eigen::Matrix3f Rd;
      Rd.col(0) = b2d.cross(b3d);
      Rd.col(1) = b2d;
      Rd.col(2) = b3d;
      const Eigen::Matrix3f E = 0.5f * (Rd.transpose() * R - R.transpose() * Rd);
      const Eigen::Vector3f e_R(E(2, 1), E(0, 2), E(1, 0));
      const Eigen::Vector3f angular_acceleration = -gains.attitude_gain * e_R - gains.angular_rate_gain * w;
      const Eigen::Vector3f torque = J.cwiseProduct(angular_acceleration) + w.cross(J.cwiseProduct(w));

      Eigen::Vector4f f = mixer * Eigen::Vector4f(thrust, torque.x(), torque.y(), torque.z());
      if (gains.torque_priority) {
        // Shift all four together (same torques, other collective) into [f(0), f(1)]; if their
        // spread is wider than that range, shrink it about its middle to fit.
        const float hi = f.maxCoeff(), lo = f.minCoeff();
        if (hi - lo <= f_max - f_min) {
          if (hi > f_max) f.array() -= hi - f_max;
          if (lo < f_min) f.array() += f_min - lo;
        } else {
          f = ((f.array() - 0.5f * (hi + lo)) * ((f_max - f_min) / (hi - lo)) + 0.5f * (f_max + f_min)).matrix();
        }
      }
      for (int m = 0; m < 4; ++m) actions(m, c) = 2 * throttle_for_thrust(P, f(m)) - 1;
    }
  };
}

}  // namespace l2f::evaluator
