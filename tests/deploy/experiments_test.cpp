// The every-seed study's scripts (deploy/experiments/seed_study.sh, training_curves.py): what
// training did is read from the runs' own curves, a failing run's policy "went wrong" at the
// first validation after its last flying one, and a real (short) study writes its tables from
// what l2f-train recorded.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/scratch_directory.hpp"
#include "../support/shell.hpp"

namespace {

namespace fs = std::filesystem;

// A run folder of a study: curve.jsonl with a validation every 20,000 steps (records every
// 10,000 carry the newest one on, as l2f-train writes them) and the test evaluation.
// `counts_endings`: each record counts 3 episodes ended by the box, 1 by the position error
// integral and 0 by anything else; otherwise it does not count endings (an older curve).
// `final_validation` >= 0: the run delivered (l2f-train --keep-best-every) and eval.json holds the
// last policy's validation.
void write_run(const fs::path& study, int workers, int seed, const std::vector<double>& validations,
               double test_survival, bool counts_endings = false, double final_validation = -1) {
  const fs::path dir = study / "runs" / ("w" + std::to_string(workers)) / "steps100000" / ("seed" + std::to_string(seed));
  fs::create_directories(dir);
  std::ofstream curve(dir / "curve.jsonl");
  nlohmann::json newest = nullptr;
  for (int step = 10'000; step <= 100'000; step += 10'000) {
    if (step % 20'000 == 0 && static_cast<std::size_t>(step / 20'000 - 1) < validations.size())
      newest = validations[static_cast<std::size_t>(step / 20'000 - 1)];
    nlohmann::json r = {{"step", step},           {"mean_episode_steps", 100 + step / 1000},
                        {"critic_loss", 0.5},     {"start_q_mean", 90.0},
                        {"start_q_min", 60.0},    {"actor_saturation", 0.25},
                        {"mean_target_q", 55.0},  {"validation_survival_rate", newest}};
    if (counts_endings) {
      r["episodes_terminated_position"] = 3;
      r["episodes_terminated_position_error_integral"] = 1;
      for (const char* zero : {"episodes_terminated_linear_velocity", "episodes_terminated_angular_velocity",
                               "episodes_terminated_orientation_error_integral", "episodes_truncated"})
        r[zero] = 0;
    }
    curve << r.dump() << '\n';
  }
  std::ofstream(dir / "eval-paper.json")
      << nlohmann::json{{"survival_rate", test_survival}, {"final_position_error_m", 0.2}}.dump();
  if (final_validation >= 0)
    std::ofstream(dir / "eval.json") << nlohmann::json{
        {"selection", {{"final_policy_validation", {{"survival_rate", final_validation}}}}}}.dump();
}

nlohmann::json run_of(const nlohmann::json& study, int workers, int seed) {
  for (const auto& r : study["runs"])
    if (r["workers"] == workers && r["seed"] == seed) return r;
  ADD_FAILURE() << "no run w" << workers << " seed " << seed << " in " << study.dump();
  return {};
}

TEST(TrainingCurves, TellWhenAFailingRunsPolicyWentWrong) {
  const fs::path study = l2f::test::scratch_directory("l2f-training-curves");
  // Validations at steps 20k, 40k, 60k, 80k, 100k (the last record has none: l2f-train does not
  // validate at its last step, so 100k carries 80k's on).
  write_run(study, 1, 0, {0.5, 0.97, 0.99, 0.6}, 0.50);  // flew at 40k and 60k, wrong from 80k
  write_run(study, 1, 1, {0.2, 0.3, 0.1, 0.4}, 0.10);    // never flew
  write_run(study, 2, 0, {0.2, 0.96, 0.5, 0.98}, 1.00, true);  // flies at its last validation
  // Flies at every periodic validation; the last policy, validated when the run delivered, does not.
  write_run(study, 2, 1, {0.96, 0.97, 0.99, 1.0}, 0.60, false, 0.58);
  const auto result = l2f::test::run_command("/usr/bin/env python3 " + l2f::test::quoted(std::string(L2F_SOURCE_DIR) +
                                                 "/deploy/experiments/training_curves.py") +
                                             " " + l2f::test::quoted(study.string()) + " 100000 20000 1 2");
  ASSERT_EQ(result.status, 0) << result.output;
  std::ifstream in(study / "training.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_EQ(j["runs"].size(), 4u) << j.dump();

  const auto wrong = run_of(j, 1, 0);
  EXPECT_FALSE(wrong["flies"].get<bool>());
  EXPECT_EQ(wrong["validations"], 4) << "one per 20,000 steps, not one per record";
  EXPECT_EQ(wrong["validations_flying"], 2);
  EXPECT_EQ(wrong["first_flying_step"], 40000);
  EXPECT_EQ(wrong["went_wrong_at_step"], 80000) << "the first validation after the last flying one";
  const auto never = run_of(j, 1, 1);
  EXPECT_TRUE(never["went_wrong_at_step"].is_null()) << "a run that never flew did not go wrong: " << never.dump();
  EXPECT_TRUE(never["first_flying_step"].is_null());
  const auto flies = run_of(j, 2, 0);
  EXPECT_TRUE(flies["flies"].get<bool>());
  EXPECT_TRUE(flies["went_wrong_at_step"].is_null()) << flies.dump();
  EXPECT_EQ(flies["late_validations_flying"], 0.5) << "2 of the 4 validations of the last 200,000 steps";
  const auto late = run_of(j, 2, 1);
  EXPECT_EQ(late["validations"], 5) << "four periodic ones and the last policy's: " << late.dump();
  EXPECT_EQ(late["went_wrong_at_step"], 100000) << "the last policy's validation, at the last step: " << late.dump();
  EXPECT_EQ(late["late_validations_flying"], 0.8) << "4 of the 5 validations of the last 200,000 steps";
  // The end of training: the records of the last 50,000 steps (60k..100k: lengths 160..200).
  EXPECT_DOUBLE_EQ(flies["mean_episode_steps_end"].get<double>(), 180.0);
  // How its episodes ended: 3 of every 4 by the box, 1 by the error integral.
  EXPECT_DOUBLE_EQ(flies["late_ended_by_box"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(flies["late_ended_by_error_integral"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(flies["late_ended_by_time_limit"].get<double>(), 0.0);
  EXPECT_TRUE(wrong["late_ended_by_box"].is_null()) << "a curve that does not count endings: " << wrong.dump();
  EXPECT_EQ(j["summary"]["flies"]["runs"], 1);
  EXPECT_EQ(j["summary"]["fails"]["runs"], 3);
  std::ifstream table(study / "training.md");
  const std::string text((std::istreambuf_iterator<char>(table)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("| 1 | 0 | 0.50 |"), std::string::npos) << text;
  EXPECT_NE(text.find("80,000"), std::string::npos) << text;
}

// The study end to end, short: l2f-train validates every 20,000 steps and the analysis reads
// what it recorded (start Q, saturation, one validation).
TEST(SeedStudy, RecordsWhatTrainingDidFromTheRunsOwnCurves) {
  const fs::path study = l2f::test::scratch_directory("l2f-seed-study");
  const auto result = l2f::test::run_command(
      "L2F_BIN=" + l2f::test::quoted(L2F_BIN_DIR) + " " +
      l2f::test::quoted(std::string(L2F_SOURCE_DIR) + "/deploy/experiments/seed_study.sh") +
      " --seeds 2 --steps 40000 --workers 1 --jobs 2 --episodes 4 --validate-every 20000 --out " +
      l2f::test::quoted(study.string()));
  ASSERT_EQ(result.status, 0) << result.output;
  for (const char* file : {"table.md", "results.json", "training.md", "training.json"})
    EXPECT_TRUE(fs::exists(study / file)) << file << " missing:\n" << result.output;
  std::ifstream in(study / "training.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_EQ(j["runs"].size(), 2u) << j.dump();
  for (const auto& r : j["runs"]) {
    EXPECT_EQ(r["validations"], 2) << "validated at step 20,000 and, as the run delivered, the last policy: "
                                   << r.dump();
    EXPECT_TRUE(r["start_q_mean_end"].is_number()) << r.dump();
    double ended = 0;
    for (const char* share : {"late_ended_by_box", "late_ended_by_velocity", "late_ended_by_error_integral",
                              "late_ended_by_time_limit"}) {
      ASSERT_TRUE(r[share].is_number()) << share << ": " << r.dump();
      ended += r[share].get<double>();
    }
    EXPECT_NEAR(ended, 1.0, 1e-12) << "shares of the episodes by how they ended: " << r.dump();
    const double saturation = r["actor_saturation_end"].get<double>();
    EXPECT_TRUE(saturation >= 0 && saturation <= 1) << r.dump();
    std::ifstream evaluation(study / "runs" / "w1" / "steps40000" / ("seed" + std::to_string(r["seed"].get<int>())) /
                             "eval-paper.json");
    EXPECT_EQ(r["survival_rate"], nlohmann::json::parse(evaluation)["survival_rate"]) << "the test evaluation's figure";
  }
  const auto bad = l2f::test::run_command(
      l2f::test::quoted(std::string(L2F_SOURCE_DIR) + "/deploy/experiments/seed_study.sh") + " --validate-every 15000");
  EXPECT_EQ(bad.status, 2) << bad.output;
  EXPECT_NE(bad.output.find("multiple of 10000"), std::string::npos) << bad.output;
}

}  // namespace
