// Trajectory tracking: the figure-eight (Lissajous) reference of FACTS.md section 5 and the
// tracking protocol of FACTS section 9. Pure: no I/O.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "config.pb.h"
#include "l2f/environment.hpp"
#include "l2f/evaluation.hpp"

namespace l2f {

// The reference at one instant.
struct ReferencePoint {
  std::array<double, 3> position_m{};
  // The analytic time derivative of position_m [m/s].
  std::array<double, 3> velocity_mps{};
  // Cycles completed (theta = 2 pi progress + pi / 2).
  double progress = 0;
};

// x = x0 + s cos(theta), y = y0 + (s / 2) sin(2 theta), z = z0 with theta = 2 pi progress + pi/2:
// a 2 s x s figure eight that starts at the centre (FACTS section 5). progress advances at
// 1 / interval_s, ramped linearly from 0 over the first ramp_s.
struct FigureEight {
  // Seconds per cycle at full speed: 5.5 ("normal") or 15 ("slow").
  double interval_s = 5.5;
  // Half the width s [m] (s = 1: 2 m x 1 m).
  double scale_m = 1.0;
  // Duration of the linear speed ramp [s].
  double ramp_s = 2.0;
  std::array<double, 3> center_m{};

  // Rate of progress at t [cycles/s].
  double progress_rate_hz(double t_s) const;
  // Progress at t: the integral of the rate from 0.
  double progress(double t_s) const;
  ReferencePoint at(double t_s) const;
};

// Tracking protocol options (FACTS section 9).
struct TrackingOptions {
  double interval_s = 5.5;
  // Full cycles flown after the ramp; the run lasts ramp + cycles x interval.
  int cycles = 2;
  // Seed of the observation noise.
  std::uint64_t seed = 0;
  // What the policy sees: clip(p - p_ref, +-position_offset_clip_m), clip(v - v_ref,
  // +-velocity_offset_clip_mps) (FACTS section 5; also in the policy snapshot).
  double position_offset_clip_m = 0.6;
  double velocity_offset_clip_mps = 2.0;
};

// Replaces p and v of an actor observation (layout of FACTS section 2) by their clipped
// offsets from the reference; the rest of the observation is left as it is.
void offset_observation(float* actor_observation, const ReferencePoint& reference, double position_clip_m,
                        double velocity_clip_mps);

struct TrackingErrors {
  // RMSE of ||p - p_ref|| including z, and of its xy part [m] (FACTS section 5).
  double rmse_m = 0;
  double rmse_xy_m = 0;
  // Largest ||p - p_ref|| [m].
  double max_error_m = 0;
  std::size_t samples = 0;
};

// Errors over samples [begin, min(flown, reference)) of two paths; none when that is empty.
std::optional<TrackingErrors> tracking_errors(const std::vector<std::array<double, 3>>& flown_m,
                                              const std::vector<std::array<double, 3>>& reference_m,
                                              std::size_t begin);

struct TrackingResult {
  double interval_s = 0;
  int cycles = 0;
  double dt_s = 0;
  // The RMSE window: from the end of the ramp to the end of the run [s].
  double window_start_s = 0;
  double duration_s = 0;
  // Steps of a complete run (duration / dt) and steps actually flown.
  std::size_t planned_steps = 0;
  std::size_t flown_steps = 0;
  // A FACTS section 3 limit was exceeded with position taken relative to the reference.
  bool terminated = false;
  Termination termination = Termination::kNone;
  // Over the flown part of the window; none when the run ended before the window.
  std::optional<TrackingErrors> errors;
  // Samples k = 0 .. flown_steps at t = k dt: time, flown and reference positions.
  std::vector<double> time_s;
  std::vector<std::array<double, 3>> flown_m;
  std::vector<std::array<double, 3>> reference_m;
};

// Flies the figure eight centred at the origin: start at rest at the origin at the exact hover
// throttle with the action history at the hover action, observation noise on, no disturbance
// (FACTS section 9). The policy gets one observation column per step. Throws
// std::invalid_argument on interval_s <= 0, cycles < 0 or a policy returning the wrong shape.
TrackingResult track_figure_eight(const EnvironmentParameters<float>& parameters, const BatchPolicy& policy,
                                  const TrackingOptions& options = {});
// The same on the evaluation parameters of a training environment (evaluation_parameters).
TrackingResult track_figure_eight(const config::EnvironmentConfig& environment, const BatchPolicy& policy,
                                  const TrackingOptions& options = {});

// rmse_m, rmse_xy_m, max_error_m (null when missing), terminated, termination, timing, and the
// paths as {"t_s": [...], "flown_m": {"x","y","z"}, "reference_m": {"x","y","z"}} at mm resolution.
nlohmann::json to_json(const TrackingResult& result);

}  // namespace l2f
