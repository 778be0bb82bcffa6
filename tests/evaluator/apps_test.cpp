// l2f-evaluator and l2f-report end to end: every file they write parses (JSON, SVG as XML) and
// holds the fields of issue 5; bad input ends with a clear error and exit code 1.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "xml_check.hpp"
#include "../support/scratch_directory.hpp"

namespace {

namespace fs = std::filesystem;

class Apps : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = l2f::test::scratch_directory("l2f_apps_test");
    for (const char* app : {"l2f-evaluator", "l2f-report"})
      ASSERT_TRUE(fs::exists(bin(app))) << bin(app) << " is not built";
  }

  static std::string bin(const std::string& name) { return std::string(L2F_BIN_DIR) + "/" + name; }
  // Runs a command line, output to a log in the test folder; returns the exit status.
  int run(const std::string& command) {
    const std::string line = command + " > " + (dir_ / "log.txt").string() + " 2>&1";
    const int status = std::system(line.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string log() const { return read(dir_ / "log.txt"); }
  static std::string read(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  static nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(read(p)); }

  fs::path dir_;
};

TEST_F(Apps, BenchmarksAndReportsWriteParsableFilesWithTheFields) {
  const std::string eval = bin("l2f-evaluator");
  const std::string flown = " --controller geometric --log-level warn";
  for (int seed = 0; seed < 2; ++seed) {
    const auto d = dir_ / ("seed" + std::to_string(seed));
    fs::create_directories(d);
    ASSERT_EQ(run(eval + " hover" + flown + " --episodes 5 --seed " + std::to_string(seed) + " --out " +
                  (d / "hover.json").string()),
              0)
        << log();
    ASSERT_EQ(run(eval + " tracking" + flown + " --interval-s 15 --cycles 1 --out " + (d / "slow.json").string()), 0)
        << log();
    ASSERT_EQ(run(eval + " tracking" + flown + " --interval-s 5.5 --cycles 1 --out " + (d / "normal.json").string()),
              0)
        << log();
  }
  const auto hover = read_json(dir_ / "seed0" / "hover.json");
  for (const char* key : {"survival_rate", "mean_episode_steps", "position_rmse_m", "xy_mean", "xy_std", "xy_cov",
                          "final_position_error_m", "mean_speed_mps", "trajectories_m"})
    EXPECT_TRUE(hover.contains(key)) << key;
  EXPECT_EQ(hover["controller"], "geometric");
  const auto slow = read_json(dir_ / "seed0" / "slow.json");
  for (const char* key : {"rmse_m", "rmse_xy_m", "max_error_m", "terminated", "flown_m", "reference_m"})
    EXPECT_TRUE(slow.contains(key)) << key;
  EXPECT_EQ(slow["interval_s"].get<double>(), 15.0);

  const auto s0 = dir_ / "seed0", s1 = dir_ / "seed1";
  const auto fig = dir_ / "figure2";
  ASSERT_EQ(run(bin("l2f-report") + " figure2 --constant-reward " + (s0 / "hover.json").string() + " " +
                (s1 / "hover.json").string() + " --error-integral " + (s0 / "hover.json").string() + " --out " +
                fig.string()),
            0)
      << log();
  const auto summary = read_json(fig / "summary.json");
  for (const char* variant : {"constant_reward", "error_integral"}) {
    ASSERT_TRUE(summary.contains(variant)) << variant;
    for (const char* key : {"policies", "mean_survival_rate", "mean_xy_std", "mean_xy_std_m"})
      EXPECT_TRUE(summary[variant].contains(key)) << variant << "." << key;
    for (const char* key : {"survival_rate", "xy_mean", "xy_std"})
      EXPECT_TRUE(summary[variant]["policies"][0].contains(key)) << variant << " policy " << key;
  }
  EXPECT_EQ(summary["constant_reward"]["policies"][1]["label"], "seed1") << "labelled by folder";
  EXPECT_TRUE(summary.contains("xy_std_ratio_error_integral_to_constant_reward"));
  const auto fig_xml = l2f::test::check_xml(read(fig / "figure2.svg"));
  EXPECT_EQ(fig_xml.error, "");
  EXPECT_EQ(fig_xml.root, "svg");
  EXPECT_NE(read(fig / "report.md").find("figure2.svg"), std::string::npos);

  const auto tab = dir_ / "table1";
  ASSERT_EQ(run(bin("l2f-report") + " table1 --slow " + (s0 / "slow.json").string() + " " + (s1 / "slow.json").string() +
                " --normal " + (s0 / "normal.json").string() + " " + (s1 / "normal.json").string() +
                " --baseline-slow geometric=" + (s0 / "slow.json").string() + " --out " + tab.string()),
            0)
      << log();
  const auto table = read_json(tab / "table1.json");
  for (const char* key : {"slow", "normal", "paper_table1_real_flight", "bar", "baseline_slow"})
    EXPECT_TRUE(table.contains(key)) << key;
  EXPECT_EQ(table["slow"]["rmse_m"]["n"], 2);
  const auto track_xml = l2f::test::check_xml(read(tab / "tracking.svg"));
  EXPECT_EQ(track_xml.error, "");
  EXPECT_NE(read(tab / "table1.md").find("real flight (paper)"), std::string::npos);
}

// --airframe replaces the config's dynamics: the geometric controller (built for the airframe
// it flies) meets another vehicle on the same starts, and the result says which file it flew.
TEST_F(Apps, AirframeFileChangesTheVehicleFlown) {
  const std::string eval = bin("l2f-evaluator") + " hover --controller geometric --log-level warn --episodes 5";
  ASSERT_EQ(run(eval + " --out " + (dir_ / "paper.json").string()), 0) << log();
  const std::string heavy = std::string(L2F_SOURCE_DIR) + "/deploy/airframes/crazyflie-heavy.textproto";
  ASSERT_EQ(run(eval + " --airframe " + heavy + " --out " + (dir_ / "heavy.json").string()), 0) << log();
  const auto paper = read_json(dir_ / "paper.json"), other = read_json(dir_ / "heavy.json");
  EXPECT_EQ(other["airframe"], heavy);
  EXPECT_FALSE(paper.contains("airframe"));
  EXPECT_NE(paper["position_rmse_m"].get<double>(), other["position_rmse_m"].get<double>())
      << "the same starts flown on another airframe";
  EXPECT_NE(run(eval + " --airframe " + std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto"), 0)
      << "a run config is not an airframe";
  EXPECT_NE(log().find("paper.textproto"), std::string::npos) << log();
}

// l2f-train --keep-best-every: the keeper of deploy/train.sh's evaluator chooses on validation
// starts during the run, finish_run delivers and tests on the FACTS 9 starts.
TEST_F(Apps, TrainerKeepsTheBestValidatedPolicyAndDeliversIt) {
  ASSERT_TRUE(fs::exists(bin("l2f-train"))) << bin("l2f-train") << " is not built";
  const auto config = dir_ / "small.textproto";
  std::ofstream(config) << "td3 { actor { hidden_width: 16 } critic { hidden_width: 16 } batch_size: 32 "
                           "critic_warmup_steps: 300 actor_warmup_steps: 500 critic_update_interval_steps: 2 "
                           "actor_update_interval_steps: 4 replay_capacity: 5000 }\n";
  const auto out = dir_ / "train";
  ASSERT_EQ(run(bin("l2f-train") + " --config " + config.string() + " --steps 3000 --keep-best-every 1000 --out " +
                out.string() + " --no-fsync --log-level warn --checkpoint-interval 0"),
            0)
      << log();
  // The JSON line is the last line of the output.
  std::string text = log();
  while (!text.empty() && text.back() == '\n') text.pop_back();
  const auto line = nlohmann::json::parse(text.substr(text.rfind('\n') + 1));
  ASSERT_TRUE(line.contains("delivered")) << text;
  const auto best = read_json(out / "best_policy.json");
  EXPECT_EQ(best["validation"]["seed"], 1) << "chosen on the validation starts";
  const auto delivered = read_json(out / "eval.json");
  EXPECT_EQ(delivered["seed"], 0) << "tested on the FACTS 9 starts";
  EXPECT_EQ(delivered["selection"]["policy_file"], "best_policy.pb");
  EXPECT_EQ(line["delivered"]["survival_rate"], delivered["survival_rate"]);
  EXPECT_EQ(line["delivered"]["policy_version"], best["policy_version"]);
  // Versions 1 and 2 were validated at steps 1000 and 2000, the final policy is version 3.
  EXPECT_GE(best["policy_version"].get<int>(), 1);
  EXPECT_LE(best["policy_version"].get<int>(), 3);
  EXPECT_TRUE(fs::exists(out / "eval-final-policy.json"));
  // The process's own use: a run that trained and evaluated took CPU and holds its replay buffer.
  EXPECT_GT(line.value("cpu_s", 0.0), 0.0) << text;
  EXPECT_GT(line.value("max_resident_mb", 0.0), 5.0) << text;
  EXPECT_LT(line.value("max_resident_mb", 0.0), 2000.0) << "a 5,000-step buffer and 16-wide networks: " << text;
}

TEST_F(Apps, BadInputEndsWithAClearError) {
  EXPECT_EQ(run(bin("l2f-evaluator") + " hover --policy " + (dir_ / "missing.pb").string()), 1);
  EXPECT_NE(log().find("cannot open policy snapshot"), std::string::npos) << log();
  {
    std::ofstream out(dir_ / "bad.pb");
    out << "\xff\xff\xff\xff not a snapshot";
  }
  EXPECT_EQ(run(bin("l2f-evaluator") + " hover --policy " + (dir_ / "bad.pb").string()), 1);
  EXPECT_NE(log().find("is not a valid PolicySnapshot"), std::string::npos) << log();
  EXPECT_EQ(run(bin("l2f-evaluator") + " hover --controller circle"), 2);
  EXPECT_NE(log().find("circle"), std::string::npos) << log();
  {
    std::ofstream out(dir_ / "broken.json");
    out << "{\"survival_rate\": ";
  }
  EXPECT_EQ(run(bin("l2f-report") + " figure2 --constant-reward " + (dir_ / "broken.json").string() +
                " --error-integral " + (dir_ / "broken.json").string() + " --out " + (dir_ / "f").string()),
            1);
  EXPECT_NE(log().find("broken.json"), std::string::npos) << log();
  {
    std::ofstream out(dir_ / "partial.json");
    out << "{\"survival_rate\": 1.0}";
  }
  EXPECT_EQ(run(bin("l2f-report") + " figure2 --constant-reward " + (dir_ / "partial.json").string() +
                " --error-integral " + (dir_ / "partial.json").string() + " --out " + (dir_ / "f").string()),
            1);
  EXPECT_NE(log().find("has no field"), std::string::npos) << log();
  // The test starts must never choose the policy they test.
  EXPECT_EQ(run(bin("l2f-evaluator") + " finish-run " + dir_.string() + " --seed 3 --validation-seed 3"), 2);
  EXPECT_NE(log().find("--validation-seed must differ from --seed"), std::string::npos) << log();
  // A directory that is not a run: the error names the missing file.
  EXPECT_EQ(run(bin("l2f-evaluator") + " finish-run " + (dir_ / "no-run").string()), 1);
  EXPECT_NE(log().find("config.textproto"), std::string::npos) << log();
}

}  // namespace
