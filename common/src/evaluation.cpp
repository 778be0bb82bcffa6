// The evaluation protocol of FACTS.md section 9.
#include "l2f/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "l2f/config.hpp"

namespace l2f {
namespace {

// Final position error window (FACTS section 9: the last 100 steps).
constexpr std::uint32_t kFinalWindowSteps = 100;

double norm3(const std::array<float, 3>& p) {
  const double x = p[0], y = p[1], z = p[2];
  return std::sqrt(x * x + y * y + z * z);
}

// Millimetre rounding keeps the plotted trajectories compact in JSON.
double round_mm(float v) { return std::round(static_cast<double>(v) * 1000.0) / 1000.0; }

}  // namespace

EvaluationResult summarize_episodes(const std::vector<EpisodeRecord>& episodes, std::uint32_t episode_step_limit,
                                    bool keep_trajectories) {
  EvaluationResult r;
  r.episodes = static_cast<int>(episodes.size());
  r.episode_step_limit = episode_step_limit;
  if (episodes.empty()) return r;

  // Moments over finite samples only: a diverged state (terminated as kPosition) is not a place.
  std::size_t total_steps = 0, survivors = 0, finite_positions = 0, finite_speeds = 0;
  double sum_squared_norm = 0, sum_speed = 0, sum_final_error = 0;
  double sum_x = 0, sum_y = 0, sum_xx = 0, sum_xy = 0, sum_yy = 0;
  for (const auto& e : episodes) {
    const std::uint32_t steps = e.steps();
    r.episode_steps.push_back(steps);
    total_steps += steps;
    const bool survived = e.termination == Termination::kNone && steps >= episode_step_limit && steps > 0;
    const Termination reason = steps == 0 && e.termination == Termination::kNone ? Termination::kPosition
                                                                                  : e.termination;
    ++r.termination_counts[termination_name(reason)];
    for (const auto& p : e.position_m) {
      const double x = p[0], y = p[1], z = p[2];
      if (!std::isfinite(x + y + z)) continue;
      ++finite_positions;
      sum_squared_norm += x * x + y * y + z * z;
      sum_x += x;
      sum_y += y;
      sum_xx += x * x;
      sum_xy += x * y;
      sum_yy += y * y;
    }
    for (float s : e.speed_mps) {
      if (!std::isfinite(s)) continue;
      ++finite_speeds;
      sum_speed += s;
    }
    if (survived) {
      ++survivors;
      const std::uint32_t window = std::min(kFinalWindowSteps, steps);
      double sum_norm = 0;
      for (std::uint32_t k = steps - window; k < steps; ++k) sum_norm += norm3(e.position_m[k]);
      sum_final_error += sum_norm / window;
    }
    if (keep_trajectories) r.trajectories_m.push_back(e.position_m);
  }
  const double n_episodes = static_cast<double>(episodes.size());
  r.survival_rate = static_cast<double>(survivors) / n_episodes;
  r.mean_episode_steps = static_cast<double>(total_steps) / n_episodes;
  if (survivors > 0) r.final_position_error_m = sum_final_error / static_cast<double>(survivors);
  if (finite_speeds > 0) r.mean_speed_mps = sum_speed / static_cast<double>(finite_speeds);
  if (finite_positions > 0) {
    const double n = static_cast<double>(finite_positions);
    r.position_rmse_m = std::sqrt(sum_squared_norm / n);
    r.xy_mean = {sum_x / n, sum_y / n};
    // Population moments; clamped at 0 against rounding of nearly constant paths.
    const double var_x = std::max(0.0, sum_xx / n - r.xy_mean[0] * r.xy_mean[0]);
    const double var_y = std::max(0.0, sum_yy / n - r.xy_mean[1] * r.xy_mean[1]);
    const double cov_xy = sum_xy / n - r.xy_mean[0] * r.xy_mean[1];
    r.xy_cov = {var_x, cov_xy, var_y};
    r.xy_std = {std::sqrt(var_x), std::sqrt(var_y)};
  }
  return r;
}

nlohmann::json to_json(const EvaluationResult& r) {
  nlohmann::json j;
  j["episodes"] = r.episodes;
  j["episode_step_limit"] = r.episode_step_limit;
  j["survival_rate"] = r.survival_rate;
  j["mean_episode_steps"] = r.mean_episode_steps;
  j["position_rmse_m"] = r.position_rmse_m;
  j["final_position_error_m"] = r.final_position_error_m ? nlohmann::json(*r.final_position_error_m) : nlohmann::json();
  j["xy_mean"] = r.xy_mean;
  j["xy_std"] = r.xy_std;
  j["xy_cov"] = r.xy_cov;
  j["mean_speed_mps"] = r.mean_speed_mps;
  j["episode_steps"] = r.episode_steps;
  j["termination_counts"] = r.termination_counts;
  if (!r.trajectories_m.empty()) {
    nlohmann::json trajectories = nlohmann::json::array();
    for (const auto& path : r.trajectories_m) {
      nlohmann::json x = nlohmann::json::array(), y = nlohmann::json::array(), z = nlohmann::json::array();
      for (const auto& p : path) {
        x.push_back(round_mm(p[0]));
        y.push_back(round_mm(p[1]));
        z.push_back(round_mm(p[2]));
      }
      trajectories.push_back({{"x", std::move(x)}, {"y", std::move(y)}, {"z", std::move(z)}});
    }
    j["trajectories_m"] = std::move(trajectories);
  }
  return j;
}

}  // namespace l2f
