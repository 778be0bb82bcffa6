// Experiment reports over many policies (issue 5): the paper's Figure 2 (hover positions of 10
// seeds with and without error-integral termination) and Table 1 (figure-eight tracking RMSE).
// Inputs are run_benchmark() JSON documents; outputs are JSON, Markdown and SVG strings.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace l2f::evaluator {

// One benchmark result and what to call it in the report (e.g. "seed3").
struct LabelledResult {
  std::string label;
  nlohmann::json result;
};

struct Figure2Input {
  // Hover results of the policies trained with the constant reward alone and with
  // error-integral termination (FACTS section 6).
  std::vector<LabelledResult> constant_reward;
  std::vector<LabelledResult> error_integral;
  // Which error-integral setting trained the second variant (config and position threshold; short,
  // it titles a panel), shown in summary.json, the figure and report.md.
  std::string error_integral_description = "paper config, threshold 0.6 m s";
};

// Per policy: survival_rate, xy_mean, xy_std, xy_cov, final_position_error_m, mean_speed_mps;
// per variant the averages (mean_survival_rate, mean_xy_std [x, y], mean_xy_std_m, mean
// distance of the xy mean from the origin, ...); the ratio of average xy std with / without the
// error integral (paper: about 0.5); the paper's claims and the bar. Throws
// std::invalid_argument naming the label and the field when a result lacks one.
nlohmann::json figure2_summary(const Figure2Input& input);
// Two panels (one per variant): visitation density, the termination box, each policy's mean
// as a dot and its one-sigma ellipse.
std::string figure2_svg(const Figure2Input& input);
// report.md: both results, the figure, and the comparison with the paper in numbers.
std::string figure2_report_md(const nlohmann::json& summary, const std::string& figure_file);

struct Table1Input {
  // Tracking results of the evaluated policies at 15 s ("slow") and 5.5 s ("normal") per cycle.
  std::vector<LabelledResult> slow;
  std::vector<LabelledResult> normal;
  // Optional reference controller flown the same way (e.g. the geometric baseline).
  std::vector<LabelledResult> baseline_slow;
  std::vector<LabelledResult> baseline_normal;
  std::string policy_description = "constant reward (this project)";
  std::string baseline_description = "geometric controller (this project)";
};

// Per run rmse_m, rmse_xy_m, max_error_m, terminated; per case (slow, normal) the mean, sample
// standard deviation, median, min and max of rmse_m and rmse_xy_m over the runs that completed
// (terminated runs are counted, not averaged); the paper's Table 1 (real flight) and the bar.
nlohmann::json table1_summary(const Table1Input& input);
// table1.md: every row of the paper's Table 1 next to the simulated rows, labelled.
std::string table1_md(const nlohmann::json& summary, const std::string& figure_file);
// Reference and flown paths in the xy-plane and the tracking error over time, per case.
std::string tracking_svg(const Table1Input& input);

// l2f-report's subcommands: read the benchmark JSON files (LABEL=PATH, or PATH labelled by its
// folder), write the report files into out_directory. Throw std::runtime_error naming the file
// that cannot be read, parsed or written.
struct Figure2Command {
  std::vector<std::string> constant_reward, error_integral;
  std::string error_integral_description = Figure2Input{}.error_integral_description;
  std::string out_directory;
};
// summary.json, figure2.svg, report.md.
void run_figure2(const Figure2Command& command);

struct Table1Command {
  std::vector<std::string> slow, normal, baseline_slow, baseline_normal;
  std::string description = "constant reward (this project)";
  std::string out_directory;
};
// table1.json, tracking.svg, table1.md.
void run_table1(const Table1Command& command);

}  // namespace l2f::evaluator
