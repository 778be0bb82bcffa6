// Figure 2 and Table 1 reports (issue 5; the paper's numbers are FACTS.md sections 5 and 6).
#include "l2f/evaluator/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "l2f/evaluator/svg_plot.hpp"

namespace l2f::evaluator {
namespace {

using nlohmann::json;

// The bar and the paper's claims (FACTS section 6, Table 1 of FACTS section 5).
constexpr double kPaperXyStdRatio = 0.5;
constexpr double kBarErrorIntegralSurvival = 0.95;
constexpr double kBarXyStdRatio = 0.6;
constexpr double kBarSlowRmse = 0.17;
constexpr double kBarNormalRmse = 0.26;
constexpr double kPositionLimitM = 0.6;

struct PaperRow {
  const char* controller;
  double slow_e, slow_exy, normal_e, normal_exy;
};
constexpr PaperRow kPaperTable1[] = {
    {"PID", 0.23, 0.22, 0.72, 0.72},
    {"Geometric (Mellinger & Kumar 2011)", 0.06, 0.04, 0.16, 0.16},
    {"Nonlinear (Brescianini et al. 2013)", 0.29, 0.11, 0.38, 0.32},
    {"INDI (Smeur et al. 2016)", 0.21, 0.21, 1.13, 1.13},
    {"RL (Molchanov et al. 2019)", 0.15, 0.13, 0.25, 0.24},
    {"RL (Gronauer et al. 2022)", 0.06, 0.05, 0.23, 0.21},
    {"RL (Eschmann et al. 2024a)", 0.08, 0.08, 0.17, 0.15},
    {"constant reward (the paper)", 0.17, 0.14, 0.26, 0.25},
};

const json& field(const LabelledResult& r, const char* name) {
  if (!r.result.is_object() || !r.result.contains(name))
    throw std::invalid_argument("result '" + r.label + "' has no field '" + name + "'");
  return r.result.at(name);
}

double number(const LabelledResult& r, const char* name) {
  const json& v = field(r, name);
  if (!v.is_number()) throw std::invalid_argument("result '" + r.label + "': field '" + name + "' is not a number");
  return v.get<double>();
}

std::optional<double> optional_number(const LabelledResult& r, const char* name) {
  const json& v = field(r, name);
  if (v.is_null()) return std::nullopt;
  if (!v.is_number()) throw std::invalid_argument("result '" + r.label + "': field '" + name + "' is not a number");
  return v.get<double>();
}

std::vector<double> numbers(const LabelledResult& r, const char* name, std::size_t count) {
  const json& v = field(r, name);
  if (!v.is_array() || v.size() != count)
    throw std::invalid_argument("result '" + r.label + "': field '" + name + "' must hold " + std::to_string(count) +
                                " numbers");
  std::vector<double> out;
  for (const auto& x : v) {
    if (!x.is_number()) throw std::invalid_argument("result '" + r.label + "': field '" + name + "' holds a non-number");
    out.push_back(x.get<double>());
  }
  return out;
}

json mean_or_null(const std::vector<double>& v) {
  if (v.empty()) return json();
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// mean, sample std, median, min, max of v (nulls when empty; std null with one value).
json statistics(std::vector<double> v) {
  json j;
  j["n"] = v.size();
  if (v.empty()) {
    j["mean"] = j["std"] = j["median"] = j["min"] = j["max"] = json();
    return j;
  }
  std::sort(v.begin(), v.end());
  const double n = static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += x;
  const double mean = s / n;
  double ss = 0;
  for (double x : v) ss += (x - mean) * (x - mean);
  j["mean"] = mean;
  j["std"] = v.size() > 1 ? json(std::sqrt(ss / (n - 1))) : json();
  const std::size_t m = v.size() / 2;
  j["median"] = v.size() % 2 == 1 ? v[m] : (v[m - 1] + v[m]) / 2;
  j["min"] = v.front();
  j["max"] = v.back();
  return j;
}

std::string fixed(const json& v, int decimals = 3) {
  if (!v.is_number()) return "n/a";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, v.get<double>());
  return buffer;
}

json variant_summary(const std::vector<LabelledResult>& results) {
  json policies = json::array();
  std::vector<double> survival, std_x, std_y, std_mean, mean_distance, final_error, speed;
  for (const auto& r : results) {
    const double s = number(r, "survival_rate");
    const auto mean = numbers(r, "xy_mean", 2), sd = numbers(r, "xy_std", 2), cov = numbers(r, "xy_cov", 3);
    const auto fin = optional_number(r, "final_position_error_m");
    const double v = number(r, "mean_speed_mps");
    policies.push_back({{"label", r.label},
                        {"survival_rate", s},
                        {"mean_episode_steps", number(r, "mean_episode_steps")},
                        {"position_rmse_m", number(r, "position_rmse_m")},
                        {"xy_mean", mean},
                        {"xy_std", sd},
                        {"xy_cov", cov},
                        {"final_position_error_m", fin ? json(*fin) : json()},
                        {"mean_speed_mps", v}});
    survival.push_back(s);
    std_x.push_back(sd[0]);
    std_y.push_back(sd[1]);
    std_mean.push_back((sd[0] + sd[1]) / 2);
    mean_distance.push_back(std::hypot(mean[0], mean[1]));
    if (fin) final_error.push_back(*fin);
    speed.push_back(v);
  }
  json j;
  j["policies"] = std::move(policies);
  j["policy_count"] = results.size();
  j["mean_survival_rate"] = mean_or_null(survival);
  j["mean_xy_std"] = results.empty() ? json() : json::array({mean_or_null(std_x), mean_or_null(std_y)});
  j["mean_xy_std_m"] = mean_or_null(std_mean);
  j["mean_xy_mean_distance_m"] = mean_or_null(mean_distance);
  j["mean_final_position_error_m"] = mean_or_null(final_error);
  j["mean_speed_mps"] = mean_or_null(speed);
  return j;
}

// Sum of the policies' xy histograms (all share range and bins, else it is skipped).
std::optional<plot::Density> pooled_density(const std::vector<LabelledResult>& results) {
  std::optional<plot::Density> d;
  for (const auto& r : results) {
    if (!r.result.contains("xy_histogram")) continue;
    const auto& h = r.result["xy_histogram"];
    const double range = h.value("range_m", 0.0);
    const int bins = h.value("bins", 0);
    const auto& counts = h["counts"];
    if (!(range > 0) || bins < 1 || !counts.is_array() || counts.size() != static_cast<std::size_t>(bins * bins))
      continue;
    if (!d) {
      d = plot::Density{};
      d->label = "visits (density, √ scale)";
      d->x_min = d->y_min = -range;
      d->x_max = d->y_max = range;
      d->nx = d->ny = bins;
      d->values.assign(static_cast<std::size_t>(bins * bins), 0.0);
    }
    if (d->nx != bins || d->x_max != range) continue;
    for (std::size_t i = 0; i < counts.size(); ++i) d->values[i] += counts[i].get<double>();
  }
  return d;
}

plot::Line box_line() {
  plot::Line box;
  box.label = "termination box ±0.6 m";
  box.color = "#555555";
  box.dashed = true;
  box.width_px = 1.2;
  box.x = {-kPositionLimitM, kPositionLimitM, kPositionLimitM, -kPositionLimitM, -kPositionLimitM};
  box.y = {-kPositionLimitM, -kPositionLimitM, kPositionLimitM, kPositionLimitM, -kPositionLimitM};
  return box;
}

plot::Panel hover_panel(const std::string& title, const std::vector<LabelledResult>& results) {
  plot::Panel p;
  p.title = title;
  p.x_label = "x [m]";
  p.y_label = "y [m]";
  p.x_min = p.y_min = -0.65;
  p.x_max = p.y_max = 0.65;
  p.equal_aspect = true;
  if (auto d = pooled_density(results)) p.densities.push_back(*d);
  p.lines.push_back(box_line());
  for (std::size_t i = 0; i < results.size(); ++i) {
    const auto& r = results[i];
    const auto mean = numbers(r, "xy_mean", 2), cov = numbers(r, "xy_cov", 3);
    auto e = plot::covariance_ellipse(mean[0], mean[1], cov[0], cov[1], cov[2]);
    e.color = plot::palette(i);
    p.ellipses.push_back(e);
    plot::Points dot;
    dot.label = r.label + " (mean, 1σ)";
    dot.color = plot::palette(i);
    dot.x = {mean[0]};
    dot.y = {mean[1]};
    p.points.push_back(dot);
  }
  return p;
}

}  // namespace

json figure2_summary(const Figure2Input& input) {
  json j;
  j["constant_reward"] = variant_summary(input.constant_reward);
  j["error_integral"] = variant_summary(input.error_integral);
  j["error_integral"]["description"] = input.error_integral_description;
  const json& a = j["error_integral"]["mean_xy_std_m"];
  const json& b = j["constant_reward"]["mean_xy_std_m"];
  j["xy_std_ratio_error_integral_to_constant_reward"] =
      a.is_number() && b.is_number() && b.get<double>() > 0 ? json(a.get<double>() / b.get<double>()) : json();
  j["paper"] = {{"xy_std_ratio", kPaperXyStdRatio},
                {"claims",
                 "without error-integral termination the policies roam inside the 0.6 m box; with it the xy "
                 "standard deviation is about half, the mean much closer to the origin, with lower velocities "
                 "and steady-state error (FACTS section 6)"}};
  const json& survival = j["error_integral"]["mean_survival_rate"];
  const json& ratio = j["xy_std_ratio_error_integral_to_constant_reward"];
  j["bar"] = {{"error_integral_mean_survival_rate_min", kBarErrorIntegralSurvival},
              {"xy_std_ratio_max", kBarXyStdRatio},
              {"survival_met", survival.is_number() && survival.get<double>() >= kBarErrorIntegralSurvival},
              {"ratio_met", ratio.is_number() && ratio.get<double>() <= kBarXyStdRatio}};
  return j;
}

std::string figure2_svg(const Figure2Input& input) {
  plot::Figure f;
  f.title = "Hover rollouts projected onto the xy-plane (100 per policy, FACTS section 9)";
  f.columns = 2;
  f.panel_width_px = 560;
  f.panel_height_px = 440;
  f.panels.push_back(hover_panel("Constant reward only", input.constant_reward));
  f.panels.push_back(
      hover_panel("With error-integral termination (" + input.error_integral_description + ")", input.error_integral));
  return plot::render_svg(f);
}

std::string figure2_report_md(const json& s, const std::string& figure_file) {
  std::ostringstream md;
  const auto& cr = s["constant_reward"];
  const auto& ei = s["error_integral"];
  md << "# Figure 2: hover precision with and without error-integral termination\n\n";
  md << "Simulation, evaluation protocol of FACTS.md section 9 (100 rollouts per policy from random "
        "initial states, fixed evaluation seeds, observation noise and disturbances on, deterministic "
        "actions). Each dot is one policy's mean xy position, each ellipse its one-sigma spread; the grey "
        "density is the pooled state visitation.\n\n";
  if (ei.contains("description"))
    md << "The error-integral variant: " << ei["description"].get<std::string>()
       << "; the constant-reward variant is the paper's config with error-integral termination off.\n\n";
  md << "![Figure 2: xy positions per policy](" << figure_file << ")\n\n";
  md << "## Averages over policies\n\n";
  md << "| | constant reward only | with error integral | ratio (with / without) | paper |\n|---|---|---|---|---|\n";
  md << "| policies | " << cr["policy_count"] << " | " << ei["policy_count"] << " | | 10 and 10 |\n";
  md << "| survival rate | " << fixed(cr["mean_survival_rate"]) << " | " << fixed(ei["mean_survival_rate"])
     << " | | |\n";
  md << "| xy std [m] (mean of x and y) | " << fixed(cr["mean_xy_std_m"]) << " | " << fixed(ei["mean_xy_std_m"])
     << " | " << fixed(s["xy_std_ratio_error_integral_to_constant_reward"], 2) << " | about 0.5 |\n";
  md << "| distance of xy mean from origin [m] | " << fixed(cr["mean_xy_mean_distance_m"]) << " | "
     << fixed(ei["mean_xy_mean_distance_m"]) << " | | much closer with the error integral |\n";
  md << "| final position error [m] | " << fixed(cr["mean_final_position_error_m"]) << " | "
     << fixed(ei["mean_final_position_error_m"]) << " | | lower with the error integral |\n";
  md << "| mean speed [m/s] | " << fixed(cr["mean_speed_mps"]) << " | " << fixed(ei["mean_speed_mps"])
     << " | | lower with the error integral |\n\n";
  md << "## Comparison with the paper\n\n";
  const json& ratio = s["xy_std_ratio_error_integral_to_constant_reward"];
  if (ratio.is_number())
    md << "- The error integral scales the average xy standard deviation by " << fixed(ratio, 2)
       << "; the paper reports about " << fixed(s["paper"]["xy_std_ratio"], 1) << ".\n";
  else
    md << "- The xy standard deviation ratio is not available (a variant has no results).\n";
  const auto& bar = s["bar"];
  md << "- Bar: error-integral mean survival rate >= " << fixed(bar["error_integral_mean_survival_rate_min"], 2)
     << ": " << (bar["survival_met"].get<bool>() ? "met" : "NOT met") << " (" << fixed(ei["mean_survival_rate"])
     << "); xy std ratio <= " << fixed(bar["xy_std_ratio_max"], 2) << ": "
     << (bar["ratio_met"].get<bool>() ? "met" : "NOT met") << ".\n\n";
  for (const char* variant : {"constant_reward", "error_integral"}) {
    md << "## Policies: " << (std::string(variant) == "constant_reward" ? "constant reward only" : "with error integral")
       << "\n\n| policy | survival | mean steps | rmse [m] | xy mean [m] | xy std [m] | final error [m] | speed [m/s] |\n"
          "|---|---|---|---|---|---|---|---|\n";
    for (const auto& p : s[variant]["policies"])
      md << "| " << p["label"].get<std::string>() << " | " << fixed(p["survival_rate"], 2) << " | "
         << fixed(p["mean_episode_steps"], 1) << " | " << fixed(p["position_rmse_m"]) << " | ("
         << fixed(p["xy_mean"][0]) << ", " << fixed(p["xy_mean"][1]) << ") | (" << fixed(p["xy_std"][0]) << ", "
         << fixed(p["xy_std"][1]) << ") | " << fixed(p["final_position_error_m"]) << " | "
         << fixed(p["mean_speed_mps"]) << " |\n";
    md << "\n";
  }
  return md.str();
}

namespace {

json tracking_case(const std::vector<LabelledResult>& results) {
  json runs = json::array();
  std::vector<double> e, exy;
  int terminated = 0;
  for (const auto& r : results) {
    const bool t = field(r, "terminated").get<bool>();
    const auto rmse = optional_number(r, "rmse_m"), rmse_xy = optional_number(r, "rmse_xy_m"),
               max_error = optional_number(r, "max_error_m");
    runs.push_back({{"label", r.label},
                    {"rmse_m", rmse ? json(*rmse) : json()},
                    {"rmse_xy_m", rmse_xy ? json(*rmse_xy) : json()},
                    {"max_error_m", max_error ? json(*max_error) : json()},
                    {"terminated", t},
                    {"interval_s", number(r, "interval_s")}});
    if (t) {
      ++terminated;
      continue;
    }
    if (rmse) e.push_back(*rmse);
    if (rmse_xy) exy.push_back(*rmse_xy);
  }
  return {{"runs", std::move(runs)},
          {"terminated", terminated},
          {"rmse_m", statistics(e)},
          {"rmse_xy_m", statistics(exy)}};
}

std::string mean_std_median(const json& st) {
  if (!st["mean"].is_number()) return "n/a";
  std::string s = fixed(st["mean"], 2);
  if (st["std"].is_number()) s += " ± " + fixed(st["std"], 2);
  s += " (median " + fixed(st["median"], 2) + ")";
  return s;
}

// The run whose rmse_m is the median of the completed runs (lower median); -1 when none.
int median_run(const std::vector<LabelledResult>& runs) {
  std::vector<std::pair<double, int>> completed;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto rmse = optional_number(runs[i], "rmse_m");
    if (rmse && !field(runs[i], "terminated").get<bool>()) completed.push_back({*rmse, static_cast<int>(i)});
  }
  if (completed.empty()) return -1;
  std::sort(completed.begin(), completed.end());
  return completed[(completed.size() - 1) / 2].second;
}

// Reference, every run thin and faint, the median run and the baseline bold; the axes cover
// the reference and everything flown.
plot::Panel xy_panel(const std::string& title, const std::vector<LabelledResult>& runs,
                     const std::vector<LabelledResult>& baseline) {
  plot::Panel p;
  p.title = title;
  p.x_label = "x [m]";
  p.y_label = "y [m]";
  p.equal_aspect = true;
  double x_lo = -1.1, x_hi = 1.1, y_lo = -0.6, y_hi = 0.6;
  bool reference_drawn = false;
  auto add = [&](const LabelledResult& r, const std::string& color, const std::string& label, bool bold) {
    const auto& flown = field(r, "flown_m");
    if (!reference_drawn) {
      const auto& ref = field(r, "reference_m");
      plot::Line l;
      l.label = "reference";
      l.color = "#000000";
      l.dashed = true;
      l.width_px = 1.8;
      l.x = ref["x"].get<std::vector<double>>();
      l.y = ref["y"].get<std::vector<double>>();
      p.lines.push_back(l);
      reference_drawn = true;
    }
    plot::Line l;
    l.label = label;
    l.color = color;
    l.width_px = bold ? 2.0 : 1.0;
    l.opacity = bold ? 1.0 : 0.45;
    l.x = flown["x"].get<std::vector<double>>();
    l.y = flown["y"].get<std::vector<double>>();
    for (double x : l.x) x_lo = std::min(x_lo, x), x_hi = std::max(x_hi, x);
    for (double y : l.y) y_lo = std::min(y_lo, y), y_hi = std::max(y_hi, y);
    p.lines.push_back(l);
  };
  const int median = median_run(runs);
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (static_cast<int>(i) != median) add(runs[i], plot::palette(i), runs[i].label, false);
  if (median >= 0) add(runs[static_cast<std::size_t>(median)], plot::palette(static_cast<std::size_t>(median)),
                       runs[static_cast<std::size_t>(median)].label + " (median e)", true);
  for (const auto& b : baseline) add(b, "#555555", "baseline: " + b.label, true);
  const double pad_x = 0.05 * (x_hi - x_lo), pad_y = 0.05 * (y_hi - y_lo);
  p.x_min = x_lo - pad_x;
  p.x_max = x_hi + pad_x;
  p.y_min = y_lo - pad_y;
  p.y_max = y_hi + pad_y;
  return p;
}

plot::Panel error_panel(const std::string& title, const std::vector<LabelledResult>& runs,
                        const std::vector<LabelledResult>& baseline) {
  plot::Panel p;
  p.title = title;
  p.x_label = "time [s]";
  p.y_label = "position error ||p - p_ref|| [m]";
  p.x_min = 0;
  p.x_max = 1;
  p.y_min = 0;
  p.y_max = 0.1;
  double window_start = 2;
  auto add = [&](const LabelledResult& r, const std::string& color, const std::string& label) {
    const auto t = field(r, "t_s").get<std::vector<double>>();
    const auto& flown = field(r, "flown_m");
    const auto& ref = field(r, "reference_m");
    const auto fx = flown["x"].get<std::vector<double>>(), fy = flown["y"].get<std::vector<double>>(),
               fz = flown["z"].get<std::vector<double>>();
    const auto rx = ref["x"].get<std::vector<double>>(), ry = ref["y"].get<std::vector<double>>(),
               rz = ref["z"].get<std::vector<double>>();
    plot::Line l;
    l.label = label;
    l.color = color;
    l.width_px = 1.2;
    const std::size_t n = std::min({t.size(), fx.size(), fy.size(), fz.size(), rx.size(), ry.size(), rz.size()});
    for (std::size_t k = 0; k < n; ++k) {
      const double e = std::sqrt((fx[k] - rx[k]) * (fx[k] - rx[k]) + (fy[k] - ry[k]) * (fy[k] - ry[k]) +
                                 (fz[k] - rz[k]) * (fz[k] - rz[k]));
      l.x.push_back(t[k]);
      l.y.push_back(e);
      p.y_max = std::max(p.y_max, e * 1.1);
    }
    p.x_max = std::max(p.x_max, number(r, "duration_s"));
    window_start = number(r, "window_start_s");
    p.lines.push_back(l);
  };
  for (std::size_t i = 0; i < runs.size(); ++i) add(runs[i], plot::palette(i), runs[i].label);
  for (const auto& b : baseline) add(b, "#555555", "baseline: " + b.label);
  plot::Line w;
  w.label = "RMSE window start";
  w.color = "#555555";
  w.dashed = true;
  w.width_px = 1;
  w.x = {window_start, window_start};
  w.y = {0, p.y_max};
  p.lines.push_back(w);
  return p;
}

}  // namespace

json table1_summary(const Table1Input& input) {
  json j;
  j["policy_description"] = input.policy_description;
  j["slow"] = tracking_case(input.slow);
  j["normal"] = tracking_case(input.normal);
  if (!input.baseline_slow.empty() || !input.baseline_normal.empty()) {
    j["baseline_description"] = input.baseline_description;
    j["baseline_slow"] = tracking_case(input.baseline_slow);
    j["baseline_normal"] = tracking_case(input.baseline_normal);
  }
  json paper = json::array();
  for (const auto& row : kPaperTable1)
    paper.push_back({{"controller", row.controller},
                     {"slow_rmse_m", row.slow_e},
                     {"slow_rmse_xy_m", row.slow_exy},
                     {"normal_rmse_m", row.normal_e},
                     {"normal_rmse_xy_m", row.normal_exy}});
  j["paper_table1_real_flight"] = std::move(paper);
  const json& slow = j["slow"]["rmse_m"]["median"];
  const json& normal = j["normal"]["rmse_m"]["median"];
  j["bar"] = {{"slow_median_rmse_max_m", kBarSlowRmse},
              {"normal_median_rmse_max_m", kBarNormalRmse},
              {"slow_met", slow.is_number() && slow.get<double>() <= kBarSlowRmse && j["slow"]["terminated"] == 0},
              {"normal_met",
               normal.is_number() && normal.get<double>() <= kBarNormalRmse && j["normal"]["terminated"] == 0},
              {"best_row_slow_rmse_m", 0.06},
              {"best_row_normal_rmse_m", 0.16},
              {"slow_gap_to_best_m", slow.is_number() ? json(slow.get<double>() - 0.06) : json()},
              {"normal_gap_to_best_m", normal.is_number() ? json(normal.get<double>() - 0.16) : json()}};
  return j;
}

namespace {

// "0.026 m above" / "0.026 m below" (a gap is median minus the best row).
std::string gap_to_best(const json& gap) {
  if (!gap.is_number()) return "no median, so no comparison with";
  const double g = gap.get<double>();
  return fixed(json(std::abs(g))) + (g > 0 ? " m above" : " m below");
}

}  // namespace

std::string table1_md(const json& s, const std::string& figure_file) {
  std::ostringstream md;
  md << "# Table 1: figure-eight tracking RMSE\n\n";
  md << "Figure eight of FACTS.md section 5 (2 m x 1 m, 2 s speed ramp, then 2 cycles), tracking protocol of "
        "FACTS section 9 (start at hover at the origin, observation noise on, disturbances off, RMSE from the end "
        "of the ramp). **Rows marked \"real flight\" are the paper's measurements on a Crazyflie; rows marked "
        "\"simulation\" are this project's simulator.** Simulated rows give mean ± standard deviation over the "
        "runs (median in brackets); runs that left the 0.6 m box around the reference are counted as terminated "
        "and not averaged.\n\n";
  md << "| controller | source | slow (15 s) e [m] | slow e_xy [m] | normal (5.5 s) e [m] | normal e_xy [m] |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& row : s["paper_table1_real_flight"])
    md << "| " << row["controller"].get<std::string>() << " | real flight (paper) | " << fixed(row["slow_rmse_m"], 2)
       << " | " << fixed(row["slow_rmse_xy_m"], 2) << " | " << fixed(row["normal_rmse_m"], 2) << " | "
       << fixed(row["normal_rmse_xy_m"], 2) << " |\n";
  auto simulated_row = [&](const std::string& name, const json& slow, const json& normal) {
    const int n_slow = static_cast<int>(slow["runs"].size()), n_normal = static_cast<int>(normal["runs"].size());
    md << "| " << name << " | simulation, " << n_slow << (n_slow == 1 ? " run" : " runs");
    if (slow["terminated"].get<int>() + normal["terminated"].get<int>() > 0)
      md << " (terminated: " << slow["terminated"] << " slow, " << normal["terminated"] << " normal)";
    (void)n_normal;
    md << " | " << mean_std_median(slow["rmse_m"]) << " | " << mean_std_median(slow["rmse_xy_m"]) << " | "
       << mean_std_median(normal["rmse_m"]) << " | " << mean_std_median(normal["rmse_xy_m"]) << " |\n";
  };
  simulated_row(s["policy_description"].get<std::string>(), s["slow"], s["normal"]);
  if (s.contains("baseline_slow"))
    simulated_row(s["baseline_description"].get<std::string>(), s["baseline_slow"], s["baseline_normal"]);
  const auto& bar = s["bar"];
  md << "\n## Against the bar\n\n";
  md << "- Slow: median e " << fixed(s["slow"]["rmse_m"]["median"]) << " m (bar <= " << fixed(bar["slow_median_rmse_max_m"], 2)
     << " m, the paper's real-flight figure): " << (bar["slow_met"].get<bool>() ? "met" : "NOT met")
     << "; " << gap_to_best(bar["slow_gap_to_best_m"]) << " the best row of Table 1 (0.06 m, real flight).\n";
  md << "- Normal: median e " << fixed(s["normal"]["rmse_m"]["median"]) << " m (bar <= "
     << fixed(bar["normal_median_rmse_max_m"], 2) << " m): " << (bar["normal_met"].get<bool>() ? "met" : "NOT met")
     << "; " << gap_to_best(bar["normal_gap_to_best_m"]) << " the best row (0.16 m, real flight).\n\n";
  md << "![Tracking: reference and flown paths, error over time](" << figure_file << ")\n\n";
  md << "## Runs\n\n| run | case | e [m] | e_xy [m] | max error [m] | terminated |\n|---|---|---|---|---|---|\n";
  for (const char* c : {"slow", "normal", "baseline_slow", "baseline_normal"}) {
    if (!s.contains(c)) continue;
    for (const auto& r : s[c]["runs"])
      md << "| " << r["label"].get<std::string>() << " | " << c << " | " << fixed(r["rmse_m"]) << " | "
         << fixed(r["rmse_xy_m"]) << " | " << fixed(r["max_error_m"]) << " | " << (r["terminated"].get<bool>() ? "yes" : "no")
         << " |\n";
  }
  return md.str();
}

std::string tracking_svg(const Table1Input& input) {
  plot::Figure f;
  f.title = "Figure-eight tracking in simulation (FACTS sections 5 and 9)";
  f.columns = 2;
  f.panel_width_px = 600;
  f.panel_height_px = 400;
  f.panels.push_back(xy_panel("Slow: 15 s per cycle", input.slow, input.baseline_slow));
  f.panels.push_back(xy_panel("Normal: 5.5 s per cycle", input.normal, input.baseline_normal));
  f.panels.push_back(error_panel("Slow: error over time", input.slow, input.baseline_slow));
  f.panels.push_back(error_panel("Normal: error over time", input.normal, input.baseline_normal));
  return plot::render_svg(f);
}

}  // namespace l2f::evaluator
