// Figure-eight reference and tracking protocol (FACTS.md sections 5 and 9).
#include "l2f/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "l2f/config.hpp"

namespace l2f {
namespace {

double round_mm(double v) { return std::round(v * 1000.0) / 1000.0; }

nlohmann::json path_json(const std::vector<std::array<double, 3>>& path) {
  nlohmann::json x = nlohmann::json::array(), y = nlohmann::json::array(), z = nlohmann::json::array();
  for (const auto& p : path) {
    x.push_back(round_mm(p[0]));
    y.push_back(round_mm(p[1]));
    z.push_back(round_mm(p[2]));
  }
  return {{"x", std::move(x)}, {"y", std::move(y)}, {"z", std::move(z)}};
}

}  // namespace

double FigureEight::progress_rate_hz(double t_s) const {
  const double full = 1.0 / interval_s;
  if (ramp_s <= 0 || t_s >= ramp_s) return full;
  return t_s <= 0 ? 0.0 : full * t_s / ramp_s;
}

double FigureEight::progress(double t_s) const {
  const double full = 1.0 / interval_s;
  if (t_s <= 0) return 0.0;
  if (ramp_s <= 0) return full * t_s;
  if (t_s < ramp_s) return full * t_s * t_s / (2.0 * ramp_s);
  return full * (ramp_s / 2.0 + (t_s - ramp_s));
}

ReferencePoint FigureEight::at(double t_s) const {
  ReferencePoint r;
  r.progress = progress(t_s);
  const double theta = 2.0 * std::numbers::pi * r.progress + std::numbers::pi / 2.0;
  const double theta_rate = 2.0 * std::numbers::pi * progress_rate_hz(t_s);
  r.position_m = {center_m[0] + scale_m * std::cos(theta), center_m[1] + scale_m / 2.0 * std::sin(2.0 * theta),
                  center_m[2]};
  r.velocity_mps = {-scale_m * std::sin(theta) * theta_rate, scale_m * std::cos(2.0 * theta) * theta_rate, 0.0};
  return r;
}

void offset_observation(float* obs, const ReferencePoint& ref, double position_clip_m, double velocity_clip_mps) {
  for (int i = 0; i < 3; ++i) {
    const double dp = static_cast<double>(obs[layout::kPosition + i]) - ref.position_m[i];
    const double dv = static_cast<double>(obs[layout::kLinearVelocity + i]) - ref.velocity_mps[i];
    obs[layout::kPosition + i] = static_cast<float>(std::clamp(dp, -position_clip_m, position_clip_m));
    obs[layout::kLinearVelocity + i] = static_cast<float>(std::clamp(dv, -velocity_clip_mps, velocity_clip_mps));
  }
}

std::optional<TrackingErrors> tracking_errors(const std::vector<std::array<double, 3>>& flown,
                                              const std::vector<std::array<double, 3>>& reference,
                                              std::size_t begin) {
  const std::size_t end = std::min(flown.size(), reference.size());
  if (begin >= end) return std::nullopt;
  TrackingErrors e;
  double sum_squared = 0, sum_squared_xy = 0;
  for (std::size_t k = begin; k < end; ++k) {
    const double dx = flown[k][0] - reference[k][0], dy = flown[k][1] - reference[k][1],
                 dz = flown[k][2] - reference[k][2];
    const double xy = dx * dx + dy * dy;
    sum_squared_xy += xy;
    sum_squared += xy + dz * dz;
    e.max_error_m = std::max(e.max_error_m, std::sqrt(xy + dz * dz));
  }
  e.samples = end - begin;
  e.rmse_m = std::sqrt(sum_squared / static_cast<double>(e.samples));
  e.rmse_xy_m = std::sqrt(sum_squared_xy / static_cast<double>(e.samples));
  return e;
}

TrackingResult track_figure_eight(const config::EnvironmentConfig& environment, const BatchPolicy& policy,
                                  const TrackingOptions& options) {
  return track_figure_eight(evaluation_parameters<float>(environment), policy, options);
}

TrackingResult track_figure_eight(const EnvironmentParameters<float>& parameters, const BatchPolicy& policy,
                                  const TrackingOptions& options) {
  if (!(options.interval_s > 0))
    throw std::invalid_argument("track_figure_eight: interval_s = " + std::to_string(options.interval_s) +
                                ", must be > 0");
  if (options.cycles < 0)
    throw std::invalid_argument("track_figure_eight: cycles = " + std::to_string(options.cycles) + ", must be >= 0");
  if (!policy) throw std::invalid_argument("track_figure_eight: empty policy");

  FigureEight reference;
  reference.interval_s = options.interval_s;
  TrackingResult r;
  r.interval_s = options.interval_s;
  r.cycles = options.cycles;
  r.dt_s = static_cast<double>(parameters.dt_s);
  r.window_start_s = reference.ramp_s;
  r.duration_s = reference.ramp_s + options.cycles * options.interval_s;
  r.planned_steps = static_cast<std::size_t>(std::llround(r.duration_s / r.dt_s));
  const auto window_begin = static_cast<std::size_t>(std::llround(r.window_start_s / r.dt_s));

  // The limits are checked here on the state relative to the reference; the environment only
  // steps, with no box of its own and no time limit (a run lasts longer than 500 steps).
  TerminationLimits<float> limits = parameters.termination;
  limits.error_integral_termination = false;
  EnvironmentParameters<float> stepping = parameters;
  stepping.termination.position_limit_m = std::numeric_limits<float>::infinity();
  stepping.termination.error_integral_termination = false;
  stepping.termination.episode_step_limit = std::numeric_limits<std::uint32_t>::max();
  QuadrotorEnvironment<float> env(stepping);

  QuadrotorState<float> start;
  start.motor_throttle.fill(parameters.dynamics.hover_throttle());
  env.reset_to(start, Disturbance<float>{});
  Rng rng = Rng::derived(options.seed, 0);

  Eigen::MatrixXf observation(parameters.actor_observation_size(), 1);  // (obs_size x 1)
  Eigen::MatrixXf action(layout::kActionSize, 1);                        // (4 x 1)
  auto record = [&](std::size_t k, const ReferencePoint& ref) {
    const auto& p = env.state().position_m;
    r.time_s.push_back(static_cast<double>(k) * r.dt_s);
    r.flown_m.push_back({p[0], p[1], p[2]});
    r.reference_m.push_back(ref.position_m);
  };
  record(0, reference.at(0.0));
  for (std::size_t k = 0; k < r.planned_steps; ++k) {
    const ReferencePoint now = reference.at(static_cast<double>(k) * r.dt_s);
    env.observe_actor(observation.col(0).data(), rng);
    offset_observation(observation.col(0).data(), now, options.position_offset_clip_m,
                       options.velocity_offset_clip_mps);
    action.setZero(layout::kActionSize, 1);
    policy(observation, action);
    if (action.rows() != layout::kActionSize || action.cols() != 1)
      throw std::invalid_argument("track_figure_eight: policy returned " + std::to_string(action.rows()) + " x " +
                                  std::to_string(action.cols()) + " actions, expected 4 x 1");
    const StepOutcome<float> out = env.step({action(0, 0), action(1, 0), action(2, 0), action(3, 0)});
    const ReferencePoint next = reference.at(static_cast<double>(k + 1) * r.dt_s);
    record(k + 1, next);
    r.flown_steps = k + 1;
    QuadrotorState<float> relative = env.state();
    for (int i = 0; i < 3; ++i) relative.position_m[i] -= static_cast<float>(next.position_m[i]);
    const Termination t = out.terminated() ? out.termination : check_termination(limits, relative);
    if (t != Termination::kNone) {
      r.terminated = true;
      r.termination = t;
      break;
    }
  }
  r.errors = tracking_errors(r.flown_m, r.reference_m, window_begin);
  return r;
}

nlohmann::json to_json(const TrackingResult& r) {
  nlohmann::json j;
  j["benchmark"] = "tracking";
  j["interval_s"] = r.interval_s;
  j["cycles"] = r.cycles;
  j["dt_s"] = r.dt_s;
  j["window_start_s"] = r.window_start_s;
  j["duration_s"] = r.duration_s;
  j["planned_steps"] = r.planned_steps;
  j["flown_steps"] = r.flown_steps;
  j["terminated"] = r.terminated;
  j["termination"] = termination_name(r.termination);
  j["rmse_m"] = r.errors ? nlohmann::json(r.errors->rmse_m) : nlohmann::json();
  j["rmse_xy_m"] = r.errors ? nlohmann::json(r.errors->rmse_xy_m) : nlohmann::json();
  j["max_error_m"] = r.errors ? nlohmann::json(r.errors->max_error_m) : nlohmann::json();
  j["window_samples"] = r.errors ? r.errors->samples : 0;
  nlohmann::json t = nlohmann::json::array();
  for (double v : r.time_s) t.push_back(std::round(v * 1e6) / 1e6);
  j["t_s"] = std::move(t);
  j["flown_m"] = path_json(r.flown_m);
  j["reference_m"] = path_json(r.reference_m);
  return j;
}

}  // namespace l2f
