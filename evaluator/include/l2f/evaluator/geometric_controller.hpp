// A hand-written geometric controller (after Lee, Leok and McClamroch 2010, the family of the
// Mellinger and Kumar 2011 row of the paper's Table 1, FACTS.md section 5) that reads the same
// actor observation as a learned policy: a baseline for the benchmarks and a known-good policy
// for their tests. It ignores the action history and does not compensate the motor lag.
#pragma once

#include "l2f/evaluation.hpp"
#include "l2f/quadrotor.hpp"

namespace l2f::evaluator {

struct GeometricControllerGains {
  // Chosen by a scan on these benchmarks (98.6 % of 500 paper starts survive, final error
  // 0.05 m; normal figure-eight RMSE 0.13 m). Commanded acceleration -k_p p - k_v v [1/s^2], [1/s].
  float position_gain = 16.0f;
  float velocity_gain = 6.0f;
  // Angular acceleration -k_R e_R - k_w w [1/s^2], [1/s].
  float attitude_gain = 150.0f;
  float angular_rate_gain = 22.0f;
  // The commanded thrust direction stays within this angle of vertical [rad].
  float max_tilt_rad = 0.6f;
  // When the four rotor thrusts the torques need do not fit the thrust curve's range, keep the
  // torques and give up collective thrust (flight stacks' "air mode" desaturation) instead of
  // clipping each rotor, which bends the torque. Off by default (the benchmarks' figures).
  bool torque_priority = false;
};

// A deterministic BatchPolicy for the given dynamics (mass, inertia, rotor layout and thrust
// curve are used to map force and torques onto the four normalized motor actions).
BatchPolicy geometric_controller(const QuadrotorParameters<float>& dynamics, const GeometricControllerGains& gains = {});

}  // namespace l2f::evaluator
