// l2f-report: the experiment reports of issue 5 from benchmark JSON files: the paper's Figure 2
// (hover with and without error-integral termination) and Table 1 (figure-eight tracking).
#include <CLI/CLI.hpp>

#include "l2f/cli.hpp"
#include "l2f/evaluator/report.hpp"
#include "l2f/log.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-report: Figure 2 and Table 1 reports from l2f-evaluator results"};
  app.require_subcommand(1);
  app.fallthrough();
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off")->capture_default_str();

  l2f::evaluator::Figure2Command f;
  auto* figure2 = app.add_subcommand("figure2", "Hover positions per policy: summary.json, figure2.svg, report.md");
  figure2->add_option("--constant-reward", f.constant_reward, "Hover results without error-integral termination")
      ->required();
  figure2->add_option("--error-integral", f.error_integral, "Hover results with error-integral termination")
      ->required();
  figure2->add_option("--error-integral-description", f.error_integral_description,
                      "Which error-integral setting trained the --error-integral policies")
      ->capture_default_str();
  figure2->add_option("--out", f.out_directory, "Output folder")->required();

  l2f::evaluator::Table1Command t;
  auto* table1 = app.add_subcommand("table1", "Tracking RMSE next to Table 1: table1.json, table1.md, tracking.svg");
  table1->add_option("--slow", t.slow, "Tracking results at 15 s per cycle")->required();
  table1->add_option("--normal", t.normal, "Tracking results at 5.5 s per cycle")->required();
  table1->add_option("--baseline-slow", t.baseline_slow, "Baseline controller at 15 s per cycle");
  table1->add_option("--baseline-normal", t.baseline_normal, "Baseline controller at 5.5 s per cycle");
  table1->add_option("--description", t.description, "Name of the evaluated policies' row")->capture_default_str();
  table1->add_option("--out", t.out_directory, "Output folder")->required();
  L2F_CLI_PARSE(app, argc, argv);

  l2f::setup_logging("report", "", log_level);
  try {
    if (*figure2)
      l2f::evaluator::run_figure2(f);
    else
      l2f::evaluator::run_table1(t);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
