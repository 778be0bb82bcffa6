// l2f-report's subcommands (l2f/evaluator/report.hpp).
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "l2f/evaluator/report.hpp"

namespace l2f::evaluator {
namespace {

namespace fs = std::filesystem;

// A result labelled by its file's folder (runs/<variant>/seed3/hover.json -> "seed3"), or by
// LABEL=PATH when given so.
LabelledResult read_result(const std::string& argument) {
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

std::vector<LabelledResult> read_results(const std::vector<std::string>& arguments) {
  std::vector<LabelledResult> out;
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

void run_figure2(const Figure2Command& c) {
  fs::create_directories(c.out_directory);
  const fs::path dir(c.out_directory);
  Figure2Input input{read_results(c.constant_reward), read_results(c.error_integral), c.error_integral_description};
  spdlog::info("figure2: {} constant-reward and {} error-integral results", input.constant_reward.size(),
               input.error_integral.size());
  const auto summary = figure2_summary(input);
  write_file(dir / "summary.json", summary.dump(2) + "\n");
  write_file(dir / "figure2.svg", figure2_svg(input));
  write_file(dir / "report.md", figure2_report_md(summary, "figure2.svg"));
}

void run_table1(const Table1Command& c) {
  fs::create_directories(c.out_directory);
  const fs::path dir(c.out_directory);
  Table1Input input;
  input.slow = read_results(c.slow);
  input.normal = read_results(c.normal);
  input.baseline_slow = read_results(c.baseline_slow);
  input.baseline_normal = read_results(c.baseline_normal);
  input.policy_description = c.description;
  spdlog::info("table1: {} slow and {} normal runs", input.slow.size(), input.normal.size());
  const auto summary = table1_summary(input);
  write_file(dir / "table1.json", summary.dump(2) + "\n");
  write_file(dir / "tracking.svg", tracking_svg(input));
  write_file(dir / "table1.md", table1_md(summary, "tracking.svg"));
}

}  // namespace l2f::evaluator
