// The policy a run delivers: the validation comparison, the keeper of best_policy.pb across
// restarts and foreign or broken files, and finish_run's eval.json / eval-final-policy.json.
#include "l2f/evaluator/selection.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <vector>

#include "../support/child_process.hpp"
#include "../support/error_of.hpp"
#include "../support/file_bytes.hpp"
#include "l2f/config.hpp"
#include "l2f/policy.hpp"

namespace l2f::evaluator {
namespace {

const char* kRunId = "selection-run";

// One IDENTITY layer 146 -> 4 with zero weights and a constant bias: the constant action `a`
// whatever it sees (distinct actions give distinct networks and results).
policy::PolicySnapshot constant_snapshot(float a, std::uint64_t version, const std::string& run_id = kRunId) {
  nn::Mlp<float> actor(layout::kActorObservationSize, {{4, nn::Activation::kIdentity}});
  actor.weights(0).setZero();
  actor.biases(0).setConstant(a);
  policy::SnapshotInfo info;
  info.run_id = run_id;
  info.policy_version = version;
  info.training_step = version * 1000;
  info.environment_hash = config::environment_hash(config::EnvironmentConfig{});
  return policy::build_snapshot(actor, info);
}

nlohmann::json hover_result(double survival_rate, double position_rmse_m) {
  return {{"benchmark", "hover"}, {"seed", kValidationSeed}, {"episodes", 100},
          {"survival_rate", survival_rate}, {"position_rmse_m", position_rmse_m},
          {"mean_episode_steps", 500.0 * survival_rate}, {"final_position_error_m", nullptr}};
}

nlohmann::json read_json(const std::filesystem::path& path) {
  return nlohmann::json::parse(test::read_bytes(path.string()));
}

class SelectionTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::scratch_directory("l2f-selection-test"); }
  std::filesystem::path dir_;
};

TEST(BetterValidation, SurvivalFirstThenEpisodeLengthThenPositionRmse) {
  EXPECT_TRUE(better_validation(hover_result(0.9, 0.5), hover_result(0.8, 0.1)));
  EXPECT_FALSE(better_validation(hover_result(0.8, 0.1), hover_result(0.9, 0.5)));
  EXPECT_TRUE(better_validation(hover_result(0.9, 0.1), hover_result(0.9, 0.2)));
  EXPECT_FALSE(better_validation(hover_result(0.9, 0.2), hover_result(0.9, 0.1)));
  // Equal survival: the longer mean flight wins over a smaller RMSE of early falls.
  nlohmann::json longer = hover_result(0.0, 0.4), shorter = hover_result(0.0, 0.2);
  longer["mean_episode_steps"] = 300.0;
  shorter["mean_episode_steps"] = 40.0;
  EXPECT_TRUE(better_validation(longer, shorter));
  EXPECT_FALSE(better_validation(shorter, longer));
  // A tie keeps the incumbent.
  EXPECT_FALSE(better_validation(hover_result(0.9, 0.1), hover_result(0.9, 0.1)));
  // Missing or non-finite values count as worst.
  nlohmann::json no_survival = hover_result(0.0, 0.1);
  no_survival.erase("survival_rate");
  EXPECT_TRUE(better_validation(hover_result(0.0, 0.5), no_survival));
  EXPECT_FALSE(better_validation(no_survival, hover_result(0.0, 0.5)));
  EXPECT_TRUE(better_validation(hover_result(0.5, 0.3), hover_result(0.5, std::nan(""))));
  EXPECT_FALSE(better_validation(hover_result(0.5, std::numeric_limits<double>::infinity()), hover_result(0.5, 0.3)));
}

nlohmann::json precise_result(double survival_rate, double final_position_error_m, int episodes = 100) {
  nlohmann::json r = hover_result(survival_rate, 0.2);
  r["final_position_error_m"] = final_position_error_m;
  r["episodes"] = episodes;
  return r;
}

TEST(BetterValidation, WithinOneEpisodeOfSurvivalTheLowerFinalErrorWins) {
  EXPECT_TRUE(better_validation(precise_result(0.99, 0.03), precise_result(1.00, 0.05)))
      << "0.99 at 0.03 m lost to 1.00 at 0.05 m: one episode of 100 decided over precision";
  EXPECT_FALSE(better_validation(precise_result(1.00, 0.05), precise_result(0.99, 0.03)));
  EXPECT_TRUE(better_validation(precise_result(1.00, 0.03), precise_result(0.99, 0.05)));
  // Two episodes apart, survival decides whatever the precision.
  EXPECT_FALSE(better_validation(precise_result(0.98, 0.01), precise_result(1.00, 0.05)));
  EXPECT_TRUE(better_validation(precise_result(1.00, 0.05), precise_result(0.98, 0.01)));
  // Equal final errors: the higher survival, then the longer flights.
  EXPECT_TRUE(better_validation(precise_result(1.00, 0.04), precise_result(0.99, 0.04)));
  EXPECT_FALSE(better_validation(precise_result(0.99, 0.04), precise_result(1.00, 0.04)));
  // One episode is the incumbent's: 0.1 of 10 episodes.
  EXPECT_TRUE(better_validation(precise_result(0.9, 0.03, 10), precise_result(1.0, 0.05, 10)));
  EXPECT_FALSE(better_validation(precise_result(0.8, 0.03, 10), precise_result(1.0, 0.05, 10)));
  // A missing final error counts as worst.
  nlohmann::json no_error = precise_result(1.00, 0.0);
  no_error.erase("final_position_error_m");
  EXPECT_TRUE(better_validation(precise_result(0.99, 0.5), no_error));
}

TEST(BetterValidation, ReplacementsWithinOneEpisodeCannotDriftBelowTheHighestSurvivalSeen) {
  // 0.98 is within one episode of the kept 0.99, but two below the 1.00 the run has seen.
  EXPECT_FALSE(better_validation(precise_result(0.98, 0.01), precise_result(0.99, 0.05), 1.00));
  EXPECT_TRUE(better_validation(precise_result(0.98, 0.01), precise_result(0.99, 0.05), 0.99));
  EXPECT_TRUE(better_validation(precise_result(0.99, 0.01), precise_result(0.99, 0.05), 1.00));
}

TEST_F(SelectionTest, TheHighestSurvivalSeenIsKeptAcrossRejectionsAndRestarts) {
  {
    BestPolicyKeeper keeper(dir_.string(), kRunId);
    ASSERT_TRUE(keeper.offer(constant_snapshot(0.1f, 1), precise_result(0.99, 0.03)));
    // Within one episode and less precise: rejected, but it raises the highest survival seen.
    EXPECT_FALSE(keeper.offer(constant_snapshot(0.2f, 2), precise_result(1.00, 0.05)));
  }
  const auto record = read_json(dir_ / "best_policy.json");
  EXPECT_EQ(record["policy_version"].get<std::uint64_t>(), 1u);
  EXPECT_DOUBLE_EQ(record["highest_validation_survival_rate"].get<double>(), 1.00);
  BestPolicyKeeper again(dir_.string(), kRunId);
  EXPECT_FALSE(again.offer(constant_snapshot(0.3f, 3), precise_result(0.98, 0.01)))
      << "a policy two episodes below the highest survival seen replaced the kept one";
  EXPECT_TRUE(again.offer(constant_snapshot(0.4f, 4), precise_result(1.00, 0.02)));
  EXPECT_EQ(policy::load_snapshot(again.policy_path()).policy_version(), 4u);
}

// A validation on the environment's airframe and one validation airframe, as run_validation
// reports it: survival_rate the lower of the two.
nlohmann::json two_airframe_result(double environment_survival, double airframe_survival, double final_error_m) {
  nlohmann::json r = precise_result(std::min(environment_survival, airframe_survival), final_error_m);
  r["environment_survival_rate"] = environment_survival;
  r["airframes"] = {{{"airframe", "environment"}, {"survival_rate", environment_survival}},
                    {{"airframe", "selection.validation_airframes[0]"}, {"survival_rate", airframe_survival}}};
  return r;
}

TEST(BetterValidation, UnderSurvivalFloorsAVersionReachingThemWinsAndThenTheLowerFinalError) {
  const SurvivalFloors floors{0.99, 0.96};
  EXPECT_TRUE(reaches_floors(two_airframe_result(0.99, 0.96, 0.03), floors));
  EXPECT_FALSE(reaches_floors(two_airframe_result(0.98, 1.00, 0.03), floors)) << "environment at 0.98 < 0.99";
  EXPECT_FALSE(reaches_floors(two_airframe_result(1.00, 0.95, 0.03), floors)) << "airframe at 0.95 < 0.96";
  EXPECT_FALSE(reaches_floors(precise_result(1.00, 0.03), floors)) << "no airframe figures reached an airframe floor";
  EXPECT_TRUE(reaches_floors(precise_result(0.99, 0.03), SurvivalFloors{0.99, 0}))
      << "without validation airframes the environment's survival is survival_rate";

  // The train.sh runs' case: 1.00 on both at 0.06 m kept, 0.99 / 0.96 at 0.03 m offered. Without
  // floors the survival four episodes lower loses; with them it reaches the floors and is more precise.
  const auto early = two_airframe_result(1.00, 1.00, 0.06), precise = two_airframe_result(0.99, 0.96, 0.03);
  EXPECT_FALSE(better_validation(precise, early, 1.00, SurvivalFloors{}));
  EXPECT_TRUE(better_validation(precise, early, 1.00, floors))
      << "a version at the floors and 0.03 m lost to one at 1.00 and 0.06 m";
  EXPECT_FALSE(better_validation(early, precise, 1.00, floors));
  // Reaching the floors beats any precision below them, and below them nothing replaces it.
  EXPECT_TRUE(better_validation(two_airframe_result(0.99, 0.96, 0.09), two_airframe_result(1.00, 0.95, 0.01), 1.00, floors));
  EXPECT_FALSE(better_validation(two_airframe_result(1.00, 0.95, 0.01), two_airframe_result(0.99, 0.96, 0.09), 1.00, floors));
  // Both at the floors and equally precise: the higher survival, then the longer flights.
  EXPECT_TRUE(better_validation(two_airframe_result(1.00, 0.98, 0.03), two_airframe_result(0.99, 0.97, 0.03), 1.00, floors));
  // Neither reaches them: the rule without floors (survival, then within one episode the error).
  const auto low = two_airframe_result(0.90, 0.80, 0.10), lower = two_airframe_result(0.90, 0.70, 0.01);
  EXPECT_EQ(better_validation(low, lower, 0.80, floors), better_validation(low, lower, 0.80));
  EXPECT_TRUE(better_validation(low, lower, 0.80, floors)) << "0.80 lost to 0.70 below the floors";
}

TEST_F(SelectionTest, AKeeperUnderFloorsKeepsThePreciseVersionThatReachesThemAndRecordsThem) {
  const SurvivalFloors floors{0.99, 0.96};
  {
    BestPolicyKeeper keeper(dir_.string(), kRunId, floors);
    ASSERT_TRUE(keeper.offer(constant_snapshot(0.1f, 1), two_airframe_result(1.00, 1.00, 0.06)));
    EXPECT_FALSE(keeper.offer(constant_snapshot(0.2f, 2), two_airframe_result(1.00, 0.93, 0.02)))
        << "a version below the airframe floor replaced one that reaches it";
    EXPECT_TRUE(keeper.offer(constant_snapshot(0.3f, 3), two_airframe_result(0.99, 0.96, 0.03)));
  }
  const auto record = read_json(dir_ / "best_policy.json");
  EXPECT_EQ(record["policy_version"].get<std::uint64_t>(), 3u);
  EXPECT_DOUBLE_EQ(record["survival_floors"]["min_survival_rate"].get<double>(), 0.99);
  EXPECT_DOUBLE_EQ(record["survival_floors"]["min_airframe_survival_rate"].get<double>(), 0.96);
  EXPECT_TRUE(record["reaches_survival_floors"].get<bool>());
  EXPECT_EQ(record["validation"]["airframes"].size(), 2u) << "the record lost the per-airframe figures";
  // A restarted keeper compares the kept record's per-airframe figures under the same floors.
  BestPolicyKeeper again(dir_.string(), kRunId, floors);
  EXPECT_FALSE(again.offer(constant_snapshot(0.4f, 4), two_airframe_result(0.98, 1.00, 0.01)));
  EXPECT_TRUE(again.offer(constant_snapshot(0.5f, 5), two_airframe_result(1.00, 0.97, 0.025)));
  EXPECT_EQ(policy::load_snapshot(again.policy_path()).policy_version(), 5u);
}

// The paper airframe's hover throttle, held: it hovers (with drift) on the paper's airframe and
// falls on the heavier one of FACTS section 10.
TEST(RunValidation, AValidationAirframeCountsByItsWorstFlight) {
  const auto snapshot = constant_snapshot(static_cast<float>(2 * QuadrotorParameters<float>{}.hover_throttle() - 1), 1);
  BenchmarkOptions options;
  options.benchmark = Benchmark::kHover;
  options.seed = kValidationSeed;
  options.episodes = 20;
  options.record_trajectories = false;
  config::RunConfig run = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  const nlohmann::json alone = run_validation(snapshot, options, run);
  options.environment = run.environment();
  EXPECT_EQ(alone.dump(), run_benchmark(snapshot, options).dump()) << "without validation airframes it is run_benchmark";
  EXPECT_FALSE(alone.contains("airframes"));

  *run.mutable_selection()->add_validation_airframes() =
      config::load_airframe_file(std::string(L2F_SOURCE_DIR) + "/deploy/airframes/crazyflie-heavy.textproto");
  const nlohmann::json both = run_validation(snapshot, options, run);
  ASSERT_EQ(both["airframes"].size(), 2u);
  const auto& own = both["airframes"][0];
  const auto& heavy = both["airframes"][1];
  EXPECT_EQ(own["mean_episode_steps"].get<double>(), alone["mean_episode_steps"].get<double>());
  EXPECT_LT(heavy["mean_episode_steps"].get<double>(), own["mean_episode_steps"].get<double>())
      << "the paper's hover throttle flew as long on the heavy airframe";
  EXPECT_EQ(both["mean_episode_steps"].get<double>(), heavy["mean_episode_steps"].get<double>());
  EXPECT_EQ(both["survival_rate"].get<double>(),
            std::min(own["survival_rate"].get<double>(), heavy["survival_rate"].get<double>()));
  EXPECT_EQ(both["environment_survival_rate"].get<double>(), alone["survival_rate"].get<double>());
  EXPECT_EQ(both["position_rmse_m"].get<double>(), alone["position_rmse_m"].get<double>())
      << "the precision figures are not the environment airframe's";
  // The floors read run_validation's own list: its heavy entry decides the airframe floor.
  const double heavy_survival = heavy["survival_rate"].get<double>();
  EXPECT_TRUE(reaches_floors(both, SurvivalFloors{0, heavy_survival}));
  ASSERT_LT(heavy_survival, 1.0) << "the heavy airframe's shorter flights lost no episode";
  EXPECT_FALSE(reaches_floors(both, SurvivalFloors{0, heavy_survival + 0.05}));
}

TEST_F(SelectionTest, KeepsOnlyImprovementsAndContinuesAfterARestart) {
  {
    BestPolicyKeeper keeper(dir_.string(), kRunId);
    EXPECT_FALSE(keeper.best().has_value());
    EXPECT_TRUE(keeper.offer(constant_snapshot(0.1f, 1), hover_result(0.5, 0.3)));
    EXPECT_FALSE(keeper.offer(constant_snapshot(0.2f, 2), hover_result(0.4, 0.1)));
    EXPECT_EQ(policy::load_snapshot(keeper.policy_path()).policy_version(), 1u) << "a worse policy replaced the best";
    EXPECT_TRUE(keeper.offer(constant_snapshot(0.3f, 3), hover_result(0.5, 0.2)));
    EXPECT_EQ(policy::load_snapshot(keeper.policy_path()).policy_version(), 3u);
  }
  const auto record = read_json(dir_ / "best_policy.json");
  EXPECT_EQ(record["policy_version"].get<std::uint64_t>(), 3u);
  EXPECT_EQ(record["training_step"].get<std::uint64_t>(), 3000u);
  EXPECT_EQ(record["run_id"].get<std::string>(), kRunId);
  EXPECT_DOUBLE_EQ(record["validation"]["position_rmse_m"].get<double>(), 0.2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "best_policy.pb.tmp"));

  // A restarted evaluator (or a resumed run) keeps comparing against version 3.
  BestPolicyKeeper again(dir_.string(), kRunId);
  ASSERT_TRUE(again.best().has_value());
  EXPECT_EQ((*again.best())["policy_version"].get<std::uint64_t>(), 3u);
  EXPECT_FALSE(again.offer(constant_snapshot(0.4f, 4), hover_result(0.5, 0.25)));
  EXPECT_TRUE(again.offer(constant_snapshot(0.5f, 5), hover_result(0.6, 0.4)));
  EXPECT_EQ(policy::load_snapshot(again.policy_path()).policy_version(), 5u);
}

TEST_F(SelectionTest, TwoKeepersOfOneRunCompareAgainstTheFilesOnDisk) {
  // Both built on an empty directory (two live evaluators, or the live one and finish_run).
  BestPolicyKeeper first(dir_.string(), kRunId), second(dir_.string(), kRunId);
  ASSERT_TRUE(first.offer(constant_snapshot(0.1f, 1), hover_result(0.8, 0.3)));
  EXPECT_FALSE(second.offer(constant_snapshot(0.2f, 2), hover_result(0.6, 0.1)))
      << "a keeper replaced the better policy another keeper had saved";
  EXPECT_EQ(policy::load_snapshot(second.policy_path()).policy_version(), 1u);
  ASSERT_TRUE(second.best().has_value());
  EXPECT_EQ((*second.best())["policy_version"].get<std::uint64_t>(), 1u);
  EXPECT_TRUE(second.offer(constant_snapshot(0.3f, 3), hover_result(0.9, 0.3)));
  EXPECT_FALSE(first.offer(constant_snapshot(0.4f, 4), hover_result(0.85, 0.1)));
  EXPECT_EQ(read_json(dir_ / "best_policy.json")["policy_version"].get<std::uint64_t>(), 3u);
}

TEST_F(SelectionTest, FilesOfAnotherRunOrBrokenFilesAreReplacedNotTrusted) {
  {
    BestPolicyKeeper other(dir_.string(), "another-run");
    ASSERT_TRUE(other.offer(constant_snapshot(0.1f, 7, "another-run"), hover_result(1.0, 0.01)));
  }
  {
    BestPolicyKeeper keeper(dir_.string(), kRunId);
    EXPECT_FALSE(keeper.best().has_value()) << "a best policy of another run was taken over";
    EXPECT_TRUE(keeper.offer(constant_snapshot(0.2f, 1), hover_result(0.0, 0.5)));
  }
  // best_policy.pb of another version than the record names (a crash between the two writes).
  policy::save_snapshot(constant_snapshot(0.3f, 9), (dir_ / "best_policy.pb").string());
  EXPECT_FALSE(BestPolicyKeeper(dir_.string(), kRunId).best().has_value()) << "mismatched pair trusted";
  // A truncated record and a corrupt snapshot.
  test::write_bytes((dir_ / "best_policy.json").string(), "{\"run_id\": \"selection-ru");
  EXPECT_FALSE(BestPolicyKeeper(dir_.string(), kRunId).best().has_value());
  {
    BestPolicyKeeper keeper(dir_.string(), kRunId);
    ASSERT_TRUE(keeper.offer(constant_snapshot(0.4f, 2), hover_result(0.1, 0.5)));
  }
  std::string bytes = test::read_bytes((dir_ / "best_policy.pb").string());
  bytes[bytes.size() / 2] ^= 0x40;
  test::write_bytes((dir_ / "best_policy.pb").string(), bytes);
  BestPolicyKeeper keeper(dir_.string(), kRunId);
  EXPECT_FALSE(keeper.best().has_value()) << "a corrupt best_policy.pb was trusted";
  EXPECT_TRUE(keeper.offer(constant_snapshot(0.5f, 3), hover_result(0.0, 0.9)));
}

TEST_F(SelectionTest, AKeptResultOnOtherStartsIsReplaced) {
  BestPolicyKeeper keeper(dir_.string(), kRunId);
  ASSERT_TRUE(keeper.offer(constant_snapshot(0.1f, 1), hover_result(1.0, 0.1)));
  nlohmann::json other_seed = hover_result(0.2, 0.5);
  other_seed["seed"] = 7;
  EXPECT_TRUE(keeper.offer(constant_snapshot(0.2f, 2), other_seed)) << "compared results of other starts";
  nlohmann::json fewer = hover_result(0.1, 0.5);
  fewer["seed"] = 7;
  fewer["episodes"] = 10;
  EXPECT_TRUE(keeper.offer(constant_snapshot(0.3f, 3), fewer));
  EXPECT_FALSE(keeper.offer(constant_snapshot(0.4f, 4), [&] {
    nlohmann::json worse = fewer;
    worse["survival_rate"] = 0.0;
    worse["mean_episode_steps"] = 0.0;
    return worse;
  }()));
  EXPECT_EQ(policy::load_snapshot(keeper.policy_path()).policy_version(), 3u);
}

TEST_F(SelectionTest, RejectsForeignSnapshotsAndNonHoverResults) {
  BestPolicyKeeper keeper(dir_.string(), kRunId);
  EXPECT_THROW(keeper.offer(constant_snapshot(0.1f, 1, "intruder"), hover_result(1, 0)), std::invalid_argument);
  nlohmann::json tracking = {{"benchmark", "tracking"}, {"rmse_m", 0.1}};
  EXPECT_THROW(keeper.offer(constant_snapshot(0.1f, 1), tracking), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "best_policy.pb"));
}

class FinishRunTest : public SelectionTest {
 protected:
  void SetUp() override {
    SelectionTest::SetUp();
    test::write_bytes((dir_ / "config.textproto").string(),
                      test::read_bytes(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto"));
    final_ = constant_snapshot(static_cast<float>(2 * QuadrotorParameters<float>{}.hover_throttle() - 1), 20);
    policy::save_snapshot(final_, (dir_ / "policy.pb").string());
  }
  nlohmann::json test_evaluation(const policy::PolicySnapshot& snapshot) const {
    BenchmarkOptions options;
    options.environment = config::load_file((dir_ / "config.textproto").string()).environment();
    options.seed = 0;
    return run_benchmark(snapshot, options);
  }
  policy::PolicySnapshot final_;
};

TEST_F(FinishRunTest, DeliversTheKeptPolicyWhenItValidatedBetter) {
  const auto kept = constant_snapshot(0.0f, 12);
  // A validation no real policy beats: the final policy cannot replace it.
  ASSERT_TRUE(BestPolicyKeeper(dir_.string(), kRunId).offer(kept, hover_result(1.0, 0.0)));
  const auto eval = finish_run(dir_.string(), RunResultOptions{});
  EXPECT_EQ(eval["policy"]["policy_version"].get<std::uint64_t>(), 12u);
  EXPECT_EQ(eval["selection"]["policy_file"].get<std::string>(), "best_policy.pb");
  EXPECT_EQ(eval["selection"]["final_policy"]["policy_version"].get<std::uint64_t>(), 20u);
  EXPECT_EQ(eval["seed"].get<std::uint64_t>(), 0u) << "eval.json is not on the test starts";
  EXPECT_EQ(eval["selection"]["final_policy_validation"]["seed"].get<std::uint64_t>(), kValidationSeed);
  // The delivered numbers are the kept policy's own test evaluation, the final's are its own.
  const auto expected = test_evaluation(kept);
  EXPECT_DOUBLE_EQ(eval["position_rmse_m"].get<double>(), expected["position_rmse_m"].get<double>());
  const auto final_eval = read_json(dir_ / "eval-final-policy.json");
  EXPECT_EQ(final_eval["policy"]["policy_version"].get<std::uint64_t>(), 20u);
  EXPECT_DOUBLE_EQ(final_eval["position_rmse_m"].get<double>(),
                   test_evaluation(final_).at("position_rmse_m").get<double>());
  EXPECT_EQ(read_json(dir_ / "eval.json"), eval);
  EXPECT_TRUE(eval.contains("trajectories_m")) << "eval.json lost the trajectories the figures need";
}

TEST_F(FinishRunTest, DeliversTheFinalPolicyWhenItValidatesBetterOrWhenAsked) {
  ASSERT_TRUE(BestPolicyKeeper(dir_.string(), kRunId)
                  .offer(constant_snapshot(0.0f, 12), hover_result(0.0, std::numeric_limits<double>::max())));
  const auto eval = finish_run(dir_.string(), RunResultOptions{});
  EXPECT_EQ(eval["policy"]["policy_version"].get<std::uint64_t>(), 20u);
  EXPECT_EQ(policy::load_snapshot((dir_ / "best_policy.pb").string()).policy_version(), 20u)
      << "the better final policy did not become best_policy.pb";
  EXPECT_DOUBLE_EQ(eval["position_rmse_m"].get<double>(), test_evaluation(final_).at("position_rmse_m").get<double>());
  // Validation and test starts differ: the same policy scores differently on them.
  EXPECT_NE(eval["selection"]["final_policy_validation"]["position_rmse_m"].get<double>(),
            eval["position_rmse_m"].get<double>());

  // The run's record of validations got the final policy's, as eval.json reports it.
  const auto logged_lines = [&] {
    std::ifstream in(dir_ / "evaluations.jsonl");
    std::vector<nlohmann::json> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
    return lines;
  };
  const auto logged = logged_lines();
  ASSERT_EQ(logged.size(), 1u) << "evaluations.jsonl lines after finish_run";
  EXPECT_EQ(logged[0]["evaluator_id"].get<std::string>(), "finish-run");
  EXPECT_EQ(logged[0]["policy_version"].get<std::uint64_t>(), 20u);
  EXPECT_EQ(logged[0]["training_step"].get<std::uint64_t>(), final_.training_step());
  EXPECT_EQ(logged[0]["seed"].get<std::uint64_t>(), kValidationSeed) << "logged on other than the validation starts";
  EXPECT_DOUBLE_EQ(logged[0]["position_rmse_m"].get<double>(),
                   eval["selection"]["final_policy_validation"]["position_rmse_m"].get<double>());

  ASSERT_TRUE(BestPolicyKeeper(dir_.string(), kRunId).offer(constant_snapshot(0.0f, 30), hover_result(1.0, 0.0)));
  RunResultOptions final_only;
  final_only.select_best = false;
  const auto forced = finish_run(dir_.string(), final_only);
  EXPECT_EQ(forced["policy"]["policy_version"].get<std::uint64_t>(), 20u);
  EXPECT_EQ(forced["selection"]["policy_file"].get<std::string>(), "policy.pb");
  EXPECT_EQ(logged_lines().size(), 1u) << "finish_run validated nothing with select_best off, yet logged";
}

TEST_F(FinishRunTest, MissingOrCorruptFinalPolicyIsAClearError) {
  std::string bytes = test::read_bytes((dir_ / "policy.pb").string());
  bytes.resize(bytes.size() / 3);
  test::write_bytes((dir_ / "policy.pb").string(), bytes);
  EXPECT_NE(test::error_of<std::exception>([&] { finish_run(dir_.string(), RunResultOptions{}); }).find("policy.pb"), std::string::npos);
  std::filesystem::remove(dir_ / "policy.pb");
  EXPECT_NE(test::error_of<std::exception>([&] { finish_run(dir_.string(), RunResultOptions{}); }).find("policy.pb"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "eval.json"));
}

}  // namespace
}  // namespace l2f::evaluator
