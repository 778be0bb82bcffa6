// A policy trained at 100 Hz, flown by the follower at 500 Hz with the history at 100 Hz (FACTS
// section 7) in the simulator: the hover survival of the FACTS section 9 protocol must stay
// within 0.02 of the evaluator's 100 Hz figure on the same 100 starts. The policy is
// tests/data/follower/precise-seed0.pb, made once with
//   l2f-train --config deploy/configs/precise.textproto --seed 0 --steps 1000000 --workers 2
//             --out /tmp/fol-policy --checkpoint-interval 0
#include <gtest/gtest.h>

#include <cstdio>

#include "l2f/actor/evaluation.hpp"
#include "l2f/config.hpp"
#include "l2f/follower/flight.hpp"
#include "l2f/follower/snapshot.hpp"
#include "l2f/policy.hpp"

namespace l2f::follower {
namespace {

const std::string kPolicy = std::string(L2F_TEST_DATA_DIR) + "/follower/precise-seed0.pb";
const std::string kConfig = std::string(L2F_SOURCE_DIR) + "/deploy/configs/precise.textproto";

TEST(FollowerControlRate, HoverSurvivalAt500HzMatchesThe100HzEvaluation) {
  const auto snapshot = policy::load_snapshot(kPolicy);
  const auto environment = config::load_file(kConfig).environment();
  ASSERT_EQ(snapshot.environment_hash(), config::environment_hash(environment))
      << "the test policy was trained in another environment than " << kConfig;
  EvaluationOptions options;
  options.episodes = 100;
  options.seed = 0;

  policy::PolicyRunner runner(snapshot);
  const EvaluationResult at_100 = evaluate_policy(
      environment, [&runner](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) { runner(obs, actions); }, options);
  const EvaluationResult at_500 = evaluate_follower(environment, from_snapshot(snapshot), options);

  std::printf("hover survival_rate: evaluator at 100 Hz %.2f, follower at 500 Hz %.2f (position_rmse %.4f vs %.4f m, "
              "final error %.4f vs %.4f m)\n",
              at_100.survival_rate, at_500.survival_rate, at_100.position_rmse_m, at_500.position_rmse_m,
              at_100.final_position_error_m.value_or(-1), at_500.final_position_error_m.value_or(-1));
  EXPECT_NEAR(at_500.survival_rate, at_100.survival_rate, 0.02)
      << "survival_rate at 500 Hz " << at_500.survival_rate << " vs the evaluator's " << at_100.survival_rate;
  EXPECT_GE(at_100.survival_rate, 0.9) << "the test policy should fly at 100 Hz";
}

TEST(FollowerControlRate, AtTheHistoryRateTheFollowerIsTheEvaluator) {
  // At 100 Hz control the follower's history is the environment's, so with the estimate noise
  // off the follower flies the same episodes the evaluator flies without observation noise.
  const auto snapshot = policy::load_snapshot(kPolicy);
  const auto environment = config::load_file(kConfig).environment();
  EvaluationOptions options;
  options.episodes = 20;
  options.observation_noise = false;
  policy::PolicyRunner runner(snapshot);
  const EvaluationResult reference = evaluate_policy(
      environment, [&runner](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) { runner(obs, actions); }, options);
  FollowerOptions at_100;
  at_100.control_rate_hz = 100;
  const EvaluationResult followed = evaluate_follower(environment, from_snapshot(snapshot), options, at_100);
  EXPECT_EQ(followed.survival_rate, reference.survival_rate);
  EXPECT_NEAR(followed.position_rmse_m, reference.position_rmse_m, 1e-3)
      << "position rmse of the follower at 100 Hz vs the evaluator without noise";
}

}  // namespace
}  // namespace l2f::follower
