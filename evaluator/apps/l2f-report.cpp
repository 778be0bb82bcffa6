// l2f-report: the experiment reports of issue 5 from benchmark JSON files: the paper's Figure 2
// (hover with and without error-integral termination) and Table 1 (figure-eight tracking).
#include <CLI/CLI.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "l2f/cli.hpp"
#include "l2f/evaluator/report.hpp"
#include "l2f/log.hpp"

namespace {

namespace fs = std::filesystem;

// A result labelled by its file's folder (runs/<variant>/seed3/hover.json -> "seed3"), or by
// LABEL=PATH when given so.
l2f::evaluator::LabelledResult read_result(const std::string& argument) {
  std::string label, path = argument;
  if (const auto eq = argument.find('='); eq != std::string::npos) {
    label = argument.substr(0, eq);
    path = argument.substr(eq + 1);
  }
  if (label.empty()) label = fs::path(path).parent_path().filename().string();
  if (label.empty()) label = fs::path(path).stem().string();
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  try {
    return {label, nlohmann::json::parse(in)};
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

std::vector<l2f::evaluator::LabelledResult> read_results(const std::vector<std::string>& arguments) {
  std::vector<l2f::evaluator::LabelledResult> out;
  for (const auto& a : arguments) out.push_back(read_result(a));
  return out;
}

void write_file(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + path.string());
  spdlog::info("wrote {}", path.string());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-report: Figure 2 and Table 1 reports from l2f-evaluator results"};
  app.require_subcommand(1);
  app.fallthrough();
  std::string out_dir, log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off")->capture_default_str();

  std::vector<std::string> constant_reward, error_integral;
  auto* figure2 = app.add_subcommand("figure2", "Hover positions per policy: summary.json, figure2.svg, report.md");
  figure2->add_option("--constant-reward", constant_reward, "Hover results without error-integral termination")
      ->required();
  figure2->add_option("--error-integral", error_integral, "Hover results with error-integral termination")
      ->required();
  std::string error_integral_description = l2f::evaluator::Figure2Input{}.error_integral_description;
  figure2->add_option("--error-integral-description", error_integral_description,
                      "Which error-integral setting trained the --error-integral policies")
      ->capture_default_str();
  figure2->add_option("--out", out_dir, "Output folder")->required();

  std::vector<std::string> slow, normal, baseline_slow, baseline_normal;
  std::string description = "constant reward (this project)";
  auto* table1 = app.add_subcommand("table1", "Tracking RMSE next to Table 1: table1.json, table1.md, tracking.svg");
  table1->add_option("--slow", slow, "Tracking results at 15 s per cycle")->required();
  table1->add_option("--normal", normal, "Tracking results at 5.5 s per cycle")->required();
  table1->add_option("--baseline-slow", baseline_slow, "Baseline controller at 15 s per cycle");
  table1->add_option("--baseline-normal", baseline_normal, "Baseline controller at 5.5 s per cycle");
  table1->add_option("--description", description, "Name of the evaluated policies' row")->capture_default_str();
  table1->add_option("--out", out_dir, "Output folder")->required();
  L2F_CLI_PARSE(app, argc, argv);

  l2f::setup_logging("report", "", log_level);
  try {
    fs::create_directories(out_dir);
    const fs::path dir(out_dir);
    if (*figure2) {
      l2f::evaluator::Figure2Input input{read_results(constant_reward), read_results(error_integral),
                                         error_integral_description};
      spdlog::info("figure2: {} constant-reward and {} error-integral results", input.constant_reward.size(),
                   input.error_integral.size());
      const auto summary = l2f::evaluator::figure2_summary(input);
      write_file(dir / "summary.json", summary.dump(2) + "\n");
      write_file(dir / "figure2.svg", l2f::evaluator::figure2_svg(input));
      write_file(dir / "report.md", l2f::evaluator::figure2_report_md(summary, "figure2.svg"));
    } else {
      l2f::evaluator::Table1Input input;
      input.slow = read_results(slow);
      input.normal = read_results(normal);
      input.baseline_slow = read_results(baseline_slow);
      input.baseline_normal = read_results(baseline_normal);
      input.policy_description = description;
      spdlog::info("table1: {} slow and {} normal runs", input.slow.size(), input.normal.size());
      const auto summary = l2f::evaluator::table1_summary(input);
      write_file(dir / "table1.json", summary.dump(2) + "\n");
      write_file(dir / "tracking.svg", l2f::evaluator::tracking_svg(input));
      write_file(dir / "table1.md", l2f::evaluator::table1_md(summary, "tracking.svg"));
    }
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
