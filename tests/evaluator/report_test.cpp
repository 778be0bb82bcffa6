// Figure 2 and Table 1 reports on synthetic benchmark results with known statistics; every
// output parses (JSON, SVG as XML) and holds the fields of issue 5.
#include "l2f/evaluator/report.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "xml_check.hpp"

namespace l2f::evaluator {
namespace {

using nlohmann::json;

LabelledResult hover(const std::string& label, double survival, double mx, double my, double sx, double sy,
                     json final_error) {
  json j;
  j["survival_rate"] = survival;
  j["mean_episode_steps"] = 500 * survival;
  j["position_rmse_m"] = 0.2;
  j["xy_mean"] = {mx, my};
  j["xy_std"] = {sx, sy};
  j["xy_cov"] = {sx * sx, 0.0, sy * sy};
  j["final_position_error_m"] = final_error;
  j["mean_speed_mps"] = 0.1;
  std::vector<std::uint64_t> counts(900, 0);
  counts[15 * 30 + 15] = 10;
  counts[3] = 1;
  j["xy_histogram"] = {{"range_m", 0.6}, {"bins", 30}, {"counts", counts}};
  return {label, j};
}

Figure2Input figure2_input() {
  Figure2Input in;
  in.constant_reward = {hover("seed0", 0.9, 0.2, -0.1, 0.2, 0.2, 0.3), hover("seed1", 0.7, -0.1, 0.1, 0.3, 0.1, json())};
  in.error_integral = {hover("seed0", 1.0, 0.05, 0.0, 0.1, 0.1, 0.1), hover("seed1", 0.96, 0.0, 0.05, 0.05, 0.1, 0.05)};
  return in;
}

TEST(Figure2Summary, AveragesAndTheStdRatio) {
  const auto s = figure2_summary(figure2_input());
  EXPECT_NEAR(s["constant_reward"]["mean_survival_rate"].get<double>(), 0.8, 1e-12);
  EXPECT_NEAR(s["error_integral"]["mean_survival_rate"].get<double>(), 0.98, 1e-12);
  // Average xy std: without (0.2 + 0.2 + 0.3 + 0.1) / 4 = 0.2, with (0.1 + 0.1 + 0.05 + 0.1) / 4 = 0.0875.
  EXPECT_NEAR(s["constant_reward"]["mean_xy_std_m"].get<double>(), 0.2, 1e-12);
  EXPECT_NEAR(s["error_integral"]["mean_xy_std_m"].get<double>(), 0.0875, 1e-12);
  EXPECT_NEAR(s["xy_std_ratio_error_integral_to_constant_reward"].get<double>(), 0.4375, 1e-12);
  EXPECT_NEAR(s["constant_reward"]["mean_xy_std"][0].get<double>(), 0.25, 1e-12);
  EXPECT_NEAR(s["constant_reward"]["mean_final_position_error_m"].get<double>(), 0.3, 1e-12)
      << "a policy without survivors has no final error and is not averaged";
  EXPECT_NEAR(s["constant_reward"]["mean_xy_mean_distance_m"].get<double>(),
              (std::hypot(0.2, 0.1) + std::hypot(0.1, 0.1)) / 2, 1e-12);
  EXPECT_TRUE(s["bar"]["survival_met"].get<bool>());
  EXPECT_TRUE(s["bar"]["ratio_met"].get<bool>());
  EXPECT_EQ(s["paper"]["xy_std_ratio"].get<double>(), 0.5);
  ASSERT_EQ(s["constant_reward"]["policies"].size(), 2u);
  for (const char* key : {"survival_rate", "xy_mean", "xy_std"})
    EXPECT_TRUE(s["constant_reward"]["policies"][0].contains(key)) << key;
  EXPECT_EQ(json::parse(s.dump()), s);
}

TEST(Figure2Summary, NamesTheErrorIntegralSetting) {
  auto in = figure2_input();
  in.error_integral_description = "precise config, threshold 0.2 m s";
  const auto s = figure2_summary(in);
  EXPECT_EQ(s["error_integral"]["description"].get<std::string>(), in.error_integral_description);
  const std::string md = figure2_report_md(s, "figure2.svg");
  EXPECT_NE(md.find(in.error_integral_description), std::string::npos) << md;
  EXPECT_NE(figure2_svg(in).find(in.error_integral_description), std::string::npos);
}

TEST(Figure2Summary, MissingFieldNamesTheResult) {
  auto in = figure2_input();
  in.error_integral[1].result.erase("xy_std");
  try {
    figure2_summary(in);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("seed1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("xy_std"), std::string::npos) << e.what();
  }
}

TEST(Figure2Outputs, SvgIsWellFormedAndReportEmbedsIt) {
  const auto in = figure2_input();
  const std::string svg = figure2_svg(in);
  const auto xml = l2f::test::check_xml(svg);
  ASSERT_EQ(xml.error, "");
  EXPECT_EQ(xml.element_counts.at("ellipse"), 4) << "one per policy";
  auto has_text = [&](const std::string& t) {
    return std::find(xml.texts.begin(), xml.texts.end(), t) != xml.texts.end();
  };
  EXPECT_TRUE(has_text("Constant reward only"));
  EXPECT_TRUE(has_text("With error-integral termination (paper config, threshold 0.6 m s)"));
  EXPECT_TRUE(has_text("x [m]"));
  EXPECT_TRUE(has_text("seed0 (mean, 1σ)"));
  const std::string md = figure2_report_md(figure2_summary(in), "figure2.svg");
  EXPECT_NE(md.find("![Figure 2"), std::string::npos);
  EXPECT_NE(md.find("(figure2.svg)"), std::string::npos);
  EXPECT_NE(md.find("0.44"), std::string::npos) << "the ratio in numbers";
  EXPECT_NE(md.find("about 0.5"), std::string::npos) << "next to the paper's";
}

LabelledResult tracking(const std::string& label, double interval, json rmse, json rmse_xy, bool terminated) {
  json j;
  j["benchmark"] = "tracking";
  j["interval_s"] = interval;
  j["rmse_m"] = rmse;
  j["rmse_xy_m"] = rmse_xy;
  j["max_error_m"] = rmse.is_number() ? json(rmse.get<double>() * 1.5) : json();
  j["terminated"] = terminated;
  j["window_start_s"] = 2.0;
  j["duration_s"] = 2 + 2 * interval;
  j["t_s"] = {0.0, 0.01, 0.02};
  j["flown_m"] = {{"x", {0.0, 0.01, 0.02}}, {"y", {0.0, 0.0, 0.01}}, {"z", {0.0, 0.0, 0.0}}};
  j["reference_m"] = {{"x", {0.0, 0.0, 0.0}}, {"y", {0.0, 0.01, 0.02}}, {"z", {0.0, 0.0, 0.0}}};
  return {label, j};
}

Table1Input table1_input() {
  Table1Input in;
  in.slow = {tracking("seed0", 15, 0.10, 0.08, false), tracking("seed1", 15, 0.20, 0.18, false),
             tracking("seed2", 15, 0.12, 0.10, false)};
  in.normal = {tracking("seed0", 5.5, 0.20, 0.19, false), tracking("seed1", 5.5, 0.40, 0.39, false),
               tracking("seed2", 5.5, json(), json(), true)};
  in.baseline_slow = {tracking("geometric", 15, 0.02, 0.02, false)};
  in.baseline_normal = {tracking("geometric", 5.5, 0.1, 0.1, false)};
  return in;
}

TEST(Table1Summary, StatisticsOverCompletedRuns) {
  const auto s = table1_summary(table1_input());
  const auto& slow = s["slow"]["rmse_m"];
  EXPECT_EQ(slow["n"], 3);
  EXPECT_NEAR(slow["mean"].get<double>(), 0.14, 1e-12);
  EXPECT_NEAR(slow["median"].get<double>(), 0.12, 1e-12);
  EXPECT_NEAR(slow["std"].get<double>(), std::sqrt((0.0016 + 0.0036 + 0.0004) / 2), 1e-12) << "sample std";
  EXPECT_NEAR(slow["min"].get<double>(), 0.10, 1e-12);
  EXPECT_NEAR(s["slow"]["rmse_xy_m"]["max"].get<double>(), 0.18, 1e-12);
  EXPECT_EQ(s["normal"]["terminated"], 1);
  EXPECT_EQ(s["normal"]["rmse_m"]["n"], 2) << "the terminated run is counted, not averaged";
  EXPECT_NEAR(s["normal"]["rmse_m"]["median"].get<double>(), 0.30, 1e-12);
  EXPECT_TRUE(s["bar"]["slow_met"].get<bool>()) << "median 0.12 <= 0.17";
  EXPECT_FALSE(s["bar"]["normal_met"].get<bool>()) << "median 0.30 > 0.26 and a run terminated";
  EXPECT_NEAR(s["bar"]["slow_gap_to_best_m"].get<double>(), 0.06, 1e-12);
  EXPECT_EQ(s["paper_table1_real_flight"].size(), 8u);
  EXPECT_TRUE(s.contains("baseline_slow"));
  EXPECT_EQ(json::parse(s.dump()), s);
}

TEST(Table1Outputs, MarkdownHasEveryPaperRowAndTheSvgParses) {
  const auto in = table1_input();
  const auto s = table1_summary(in);
  const std::string md = table1_md(s, "tracking.svg");
  for (const char* row : {"PID", "Geometric (Mellinger & Kumar 2011)", "Nonlinear (Brescianini et al. 2013)",
                          "INDI (Smeur et al. 2016)", "RL (Molchanov et al. 2019)", "RL (Gronauer et al. 2022)",
                          "RL (Eschmann et al. 2024a)", "constant reward (the paper)"})
    EXPECT_NE(md.find(std::string("| ") + row + " | real flight (paper)"), std::string::npos) << row;
  EXPECT_NE(md.find("constant reward (this project) | simulation"), std::string::npos);
  EXPECT_NE(md.find("geometric controller (this project) | simulation"), std::string::npos);
  EXPECT_NE(md.find("0.14 ± 0.05 (median 0.12)"), std::string::npos) << md;
  EXPECT_NE(md.find("(tracking.svg)"), std::string::npos);
  EXPECT_NE(md.find("0.060 m above the best row of Table 1"), std::string::npos) << "slow median 0.12 vs 0.06";
  const auto xml = l2f::test::check_xml(tracking_svg(in));
  ASSERT_EQ(xml.error, "");
  auto has_text = [&](const std::string& t) {
    return std::find(xml.texts.begin(), xml.texts.end(), t) != xml.texts.end();
  };
  EXPECT_TRUE(has_text("reference"));
  EXPECT_TRUE(has_text("time [s]"));
  EXPECT_TRUE(has_text("position error ||p - p_ref|| [m]"));
  EXPECT_TRUE(has_text("baseline: geometric"));
  EXPECT_TRUE(has_text("seed2 (median e)")) << "slow: 0.10, 0.20, 0.12";
  EXPECT_TRUE(has_text("seed0 (median e)")) << "normal: the lower median of the two completed runs";
}

}  // namespace
}  // namespace l2f::evaluator
