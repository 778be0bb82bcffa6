// The learning-curve schema shared by l2f-train and the service: curve.jsonl and curve.csv hold
// the same records under the same column names; "not available" is JSON null and an empty cell;
// a resumed run appends without a second header.
#include "l2f/learner/curve.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../support/child_process.hpp"

namespace l2f::learner {
namespace {

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> split(const std::string& row) {
  std::vector<std::string> cells;
  std::stringstream in(row);
  for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
  if (!row.empty() && row.back() == ',') cells.emplace_back();
  return cells;
}

CurveRecord sample(std::uint64_t step) {
  CurveRecord r;
  r.step = step;
  r.wall_s = 1.25 * static_cast<double>(step) / 1000;
  r.transitions_per_s = 812.5;
  r.episodes = 3;
  r.mean_episode_steps = 120.5;
  r.critic_updates = step / 10;
  r.actor_updates = step / 20;
  r.critic_loss = 0.03125;
  return r;  // actor_loss, policy_version and validation_survival_rate not available
}

TEST(Curve, JsonAndCsvCarryTheSameRecordsUnderTheSameColumns) {
  const std::string dir = test::scratch_directory("l2f-curve");
  {
    CurveWriter writer(dir, false);
    writer.write(sample(1000));
    writer.write(sample(2000));
  }
  const auto json_lines = lines_of(dir + "/curve.jsonl");
  const auto csv_lines = lines_of(dir + "/curve.csv");
  ASSERT_EQ(json_lines.size(), 2u);
  ASSERT_EQ(csv_lines.size(), 3u) << "a header and two rows";
  const auto header = split(csv_lines[0]);
  EXPECT_EQ(header, curve_columns());
  for (std::size_t k = 0; k < 2; ++k) {
    const auto j = nlohmann::json::parse(json_lines[k]);
    const auto cells = split(csv_lines[k + 1]);
    ASSERT_EQ(cells.size(), header.size()) << "row " << k << ": " << csv_lines[k + 1];
    ASSERT_EQ(j.size(), header.size()) << json_lines[k];
    for (std::size_t c = 0; c < header.size(); ++c) {
      ASSERT_TRUE(j.contains(header[c])) << header[c] << " missing in " << json_lines[k];
      if (j[header[c]].is_null()) {
        EXPECT_EQ(cells[c], "") << header[c] << ": null in JSON but '" << cells[c] << "' in CSV";
      } else {
        EXPECT_DOUBLE_EQ(std::stod(cells[c]), j[header[c]].get<double>()) << header[c];
      }
    }
  }
  const auto first = nlohmann::json::parse(json_lines[0]);
  EXPECT_EQ(first["step"], 1000);
  EXPECT_EQ(first["critic_updates"], 100);
  EXPECT_DOUBLE_EQ(first["critic_loss"].get<double>(), 0.03125);
  EXPECT_TRUE(first["actor_loss"].is_null());
  EXPECT_TRUE(first["validation_survival_rate"].is_null());
}

TEST(Curve, AppendContinuesWithoutASecondHeaderAndFreshStartTruncates) {
  const std::string dir = test::scratch_directory("l2f-curve-append");
  { CurveWriter(dir, false).write(sample(1000)); }
  { CurveWriter(dir, true).write(sample(2000)); }
  auto csv = lines_of(dir + "/curve.csv");
  ASSERT_EQ(csv.size(), 3u);
  EXPECT_EQ(split(csv[0]), curve_columns());
  EXPECT_EQ(split(csv[2])[0], "2000");
  EXPECT_EQ(lines_of(dir + "/curve.jsonl").size(), 2u);
  { CurveWriter(dir, false).write(sample(3000)); }
  EXPECT_EQ(lines_of(dir + "/curve.csv").size(), 2u);
  EXPECT_EQ(lines_of(dir + "/curve.jsonl").size(), 1u);
}

// A run resumed by a build with more columns: the older curve.csv (its header a prefix of
// today's) is rewritten with empty cells for the new columns, so the file keeps one header; a
// header of another schema is an error naming the file.
TEST(Curve, AppendToACurveOfFewerColumnsWidensItsRows) {
  const std::string dir = test::scratch_directory("l2f-curve-widen");
  const std::size_t old_columns = 11;  // up to validation_survival_rate
  ASSERT_LT(old_columns, curve_columns().size());
  {
    std::ofstream old(dir + "/curve.csv");
    for (std::size_t i = 0; i < old_columns; ++i) old << (i ? "," : "") << curve_columns()[i];
    old << "\n1000,1.25,812.5,3,120.5,100,50,0.03125,,,\n";
  }
  { CurveWriter(dir, true).write(sample(2000)); }
  const auto csv = lines_of(dir + "/curve.csv");
  ASSERT_EQ(csv.size(), 3u);
  EXPECT_EQ(split(csv[0]), curve_columns());
  const auto widened = split(csv[1]);
  ASSERT_EQ(widened.size(), curve_columns().size()) << csv[1];
  EXPECT_EQ(widened[0], "1000");
  EXPECT_EQ(widened[7], "0.03125");
  EXPECT_EQ(widened.back(), "") << "a column the old build did not have is not available";
  EXPECT_EQ(split(csv[2]).size(), curve_columns().size());

  const std::string foreign = test::scratch_directory("l2f-curve-foreign");
  std::ofstream(foreign + "/curve.csv") << "time,reward\n1,2\n";
  try {
    CurveWriter(foreign, true);
    FAIL() << "a curve.csv of another schema was appended to";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("curve.csv"), std::string::npos) << e.what();
  }
  EXPECT_EQ(lines_of(foreign + "/curve.csv").size(), 2u) << "the foreign file is left as it was";
}

TEST(Curve, UnwritableDirectoryNamesTheFile) {
  try {
    CurveWriter("/proc/l2f-no-such-dir", false);
    FAIL() << "no error for an unwritable directory";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("l2f-no-such-dir"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace l2f::learner
