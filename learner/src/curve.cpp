// The learning-curve schema and its two files (learner/include/l2f/learner/curve.hpp).
#include "l2f/learner/curve.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace l2f::learner {
namespace {

// The record as (column, value) in column order; counts are exact in a double up to 2^53.
std::vector<double> values_of(const CurveRecord& r) {
  return {static_cast<double>(r.step),
          r.wall_s,
          r.transitions_per_s,
          static_cast<double>(r.episodes),
          r.mean_episode_steps,
          static_cast<double>(r.critic_updates),
          static_cast<double>(r.actor_updates),
          r.critic_loss,
          r.actor_loss,
          r.policy_version,
          r.validation_survival_rate,
          r.start_q_mean,
          r.start_q_min,
          r.actor_saturation,
          r.mean_target_q,
          r.episodes_terminated_position,
          r.episodes_terminated_linear_velocity,
          r.episodes_terminated_angular_velocity,
          r.episodes_terminated_position_error_integral,
          r.episodes_terminated_orientation_error_integral,
          r.episodes_truncated};
}

std::ofstream open(const std::filesystem::path& path, bool append) {
  std::ofstream out(path, append ? std::ios::app : std::ios::trunc);
  if (!out) throw std::runtime_error("cannot open " + path.string() + ": " + std::strerror(errno));
  return out;
}

}  // namespace

const std::vector<std::string>& curve_columns() {
  static const std::vector<std::string> columns{"step",          "wall_s",         "transitions_per_s",
                                                "episodes",      "mean_episode_steps", "critic_updates",
                                                "actor_updates", "critic_loss",    "actor_loss",
                                                "policy_version", "validation_survival_rate",
                                                "start_q_mean",  "start_q_min",    "actor_saturation",
                                                "mean_target_q",
                                                "episodes_terminated_position",
                                                "episodes_terminated_linear_velocity",
                                                "episodes_terminated_angular_velocity",
                                                "episodes_terminated_position_error_integral",
                                                "episodes_terminated_orientation_error_integral",
                                                "episodes_truncated"};
  return columns;
}

std::string to_json_line(const CurveRecord& record) {
  const auto values = values_of(record);
  nlohmann::ordered_json j;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double v = values[i];
    if (!std::isfinite(v)) {
      j[curve_columns()[i]] = nullptr;
    } else if (v == std::floor(v) && std::fabs(v) < 9.007199254740992e15) {
      j[curve_columns()[i]] = static_cast<std::int64_t>(v);
    } else {
      j[curve_columns()[i]] = v;
    }
  }
  return j.dump();
}

std::string to_csv_row(const CurveRecord& record) {
  std::ostringstream row;
  row.precision(10);
  const auto values = values_of(record);
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) row << ',';
    if (std::isfinite(values[i])) row << values[i];
  }
  return row.str();
}

namespace {

std::string header_line() {
  std::string header;
  for (std::size_t i = 0; i < curve_columns().size(); ++i) header += (i ? "," : "") + curve_columns()[i];
  return header;
}

// A curve.csv that a resumed run continues may come from a build with fewer columns: columns are
// only ever appended, so its header is a prefix of today's. Its rows are then rewritten with
// empty cells (not available) for the new columns, through a temporary file renamed over it, so
// that one file keeps one header. Any other header is not this schema: a clear error.
void upgrade_csv_columns(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::string header;
  std::getline(in, header);
  const std::string current = header_line();
  if (header == current) return;
  if (current.compare(0, header.size(), header) != 0 || current[header.size()] != ',')
    throw std::runtime_error(path.string() + " has the columns '" + header + "', not a prefix of this build's '" +
                             current + "': move it away to resume");
  const auto missing = static_cast<std::size_t>(std::count(current.begin() + static_cast<std::ptrdiff_t>(header.size()),
                                                           current.end(), ','));
  const std::filesystem::path temporary = path.string() + ".tmp";
  {
    std::ofstream out = open(temporary, false);
    out << current << '\n';
    for (std::string row; std::getline(in, row);) out << row << std::string(missing, ',') << '\n';
    if (!out.flush()) throw std::runtime_error("cannot write " + temporary.string() + ": " + std::strerror(errno));
  }
  std::filesystem::rename(temporary, path);
}

}  // namespace

CurveWriter::CurveWriter(const std::string& directory, bool append) {
  namespace fs = std::filesystem;
  fs::create_directories(directory);
  const fs::path csv_path = fs::path(directory) / "curve.csv";
  const bool csv_has_header = append && fs::exists(csv_path) && fs::file_size(csv_path) > 0;
  if (csv_has_header) upgrade_csv_columns(csv_path);
  jsonl_ = open(fs::path(directory) / "curve.jsonl", append);
  csv_ = open(csv_path, append);
  if (!csv_has_header) csv_ << header_line() << '\n' << std::flush;
}

void CurveWriter::write(const CurveRecord& record) {
  jsonl_ << to_json_line(record) << '\n' << std::flush;
  csv_ << to_csv_row(record) << '\n' << std::flush;
}

}  // namespace l2f::learner
