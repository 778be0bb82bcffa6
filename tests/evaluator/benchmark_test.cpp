// run_benchmark on functions and on policy snapshots, and the xy histogram.
#include "l2f/evaluator/benchmark.hpp"

#include <gtest/gtest.h>


#include "l2f/config.hpp"
#include "l2f/evaluator/geometric_controller.hpp"
#include "l2f/policy.hpp"

namespace l2f::evaluator {
namespace {

const float kHoverAction = 2 * QuadrotorParameters<float>{}.hover_throttle() - 1;

// One IDENTITY layer 146 -> 4 with zero weights: the constant hover action whatever it sees.
policy::PolicySnapshot hover_snapshot() {
  nn::Mlp<float> actor(layout::kActorObservationSize, {{4, nn::Activation::kIdentity}});
  actor.weights(0).setZero();
  actor.biases(0).setConstant(kHoverAction);
  policy::SnapshotInfo info;
  info.run_id = "test";
  info.policy_version = 3;
  info.training_step = 1000;
  info.environment_hash = config::environment_hash(config::EnvironmentConfig{});
  return policy::build_snapshot(actor, info);
}

TEST(BenchmarkName, ParsesAndRejects) {
  EXPECT_EQ(benchmark_from_name("hover"), Benchmark::kHover);
  EXPECT_EQ(benchmark_from_name("tracking"), Benchmark::kTracking);
  EXPECT_THROW(benchmark_from_name("circle"), std::invalid_argument);
  EXPECT_STREQ(benchmark_name(Benchmark::kTracking), "tracking");
}

TEST(XyHistogram, CountsPositionsInTheirCells) {
  const std::vector<std::vector<std::array<float, 3>>> paths{{{-0.55f, -0.55f, 0}, {0.01f, 0.01f, 0}, {0.7f, 0, 0}},
                                                             {{0.01f, 0.02f, 0.3f}}};
  const auto h = xy_histogram(paths, 0.6, 12);
  ASSERT_EQ(h.counts.size(), 144u);
  std::uint64_t total = 0;
  for (auto c : h.counts) total += c;
  EXPECT_EQ(total, 3u) << "the point at x = 0.7 is outside";
  EXPECT_EQ(h.counts[0], 1u) << "(-0.55, -0.55) in the first cell";
  EXPECT_EQ(h.counts[6 * 12 + 6], 2u) << "both points just above the origin in cell (6, 6)";
  EXPECT_THROW(xy_histogram(paths, 0, 10), std::invalid_argument);
}

TEST(RunBenchmark, HoverJsonHoldsTheIssueFields) {
  BenchmarkOptions options;
  options.episodes = 20;
  options.seed = 4;
  const auto policy = geometric_controller(evaluation_parameters<float>(options.environment).dynamics);
  const auto j = run_benchmark(policy, options);
  for (const char* key : {"survival_rate", "mean_episode_steps", "position_rmse_m", "xy_mean", "xy_std", "xy_cov",
                          "final_position_error_m", "mean_speed_mps", "trajectories_m", "xy_histogram", "benchmark",
                          "seed", "episode_steps", "termination_counts"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["benchmark"], "hover");
  EXPECT_EQ(j["seed"], 4);
  EXPECT_GE(j["survival_rate"].get<double>(), 0.9);
  EXPECT_EQ(j["trajectories_m"].size(), 20u);
  std::uint64_t steps = 0, visits = 0;
  for (std::size_t i = 0; i < 20; ++i) {
    const auto n = j["episode_steps"][i].get<std::uint64_t>();
    EXPECT_EQ(j["trajectories_m"][i]["x"].size(), n) << "episode " << i;
    steps += n;
  }
  for (const auto& c : j["xy_histogram"]["counts"]) visits += c.get<std::uint64_t>();
  const auto terminated = static_cast<std::uint64_t>(std::lround(20 * (1 - j["survival_rate"].get<double>())));
  // Every position is inside the box except the last one of a terminated episode.
  EXPECT_LE(visits, steps);
  EXPECT_GE(visits, steps - terminated);
  options.record_trajectories = false;
  EXPECT_FALSE(run_benchmark(policy, options).contains("trajectories_m"));
}

TEST(RunBenchmark, TrackingJsonHoldsTheIssueFields) {
  BenchmarkOptions options;
  options.benchmark = Benchmark::kTracking;
  options.interval_s = 15;
  options.cycles = 1;
  const auto policy = geometric_controller(evaluation_parameters<float>(options.environment).dynamics);
  const auto j = run_benchmark(policy, options);
  for (const char* key : {"rmse_m", "rmse_xy_m", "max_error_m", "terminated", "flown_m", "reference_m", "t_s"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_FALSE(j["terminated"].get<bool>());
  EXPECT_EQ(j["t_s"].size(), 1701u) << "(2 + 15) s at 100 Hz, both ends";
  EXPECT_LT(j["rmse_m"].get<double>(), 0.05);
}

TEST(RunBenchmark, SnapshotFliesLikeTheFunctionItEncodes) {
  BenchmarkOptions options;
  options.episodes = 10;
  const auto snapshot = hover_snapshot();
  const auto from_snapshot = run_benchmark(snapshot, options);
  const BatchPolicy constant = [](const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) {
    a.setConstant(4, obs.cols(), kHoverAction);
  };
  const auto from_function = run_benchmark(constant, options);
  EXPECT_EQ(from_snapshot["episode_steps"], from_function["episode_steps"]);
  EXPECT_DOUBLE_EQ(from_snapshot["position_rmse_m"].get<double>(), from_function["position_rmse_m"].get<double>());
  EXPECT_EQ(from_snapshot["policy"]["run_id"], "test");
  EXPECT_EQ(from_snapshot["policy"]["policy_version"], 3);
  EXPECT_TRUE(from_snapshot["policy"]["environment_hash_matches"].get<bool>()) << "trained in the default environment";
  auto other = snapshot;
  other.set_environment_hash(config::environment_hash(options.environment) + 1);
  EXPECT_FALSE(run_benchmark(other, options)["policy"]["environment_hash_matches"].get<bool>());
}

TEST(RunBenchmark, SnapshotsThatFailVerificationOrDoNotFitAreRejected) {
  BenchmarkOptions options;
  options.episodes = 2;
  auto tampered = hover_snapshot();
  tampered.mutable_layers(0)->set_biases(0, 0.5f);
  EXPECT_THROW(run_benchmark(tampered, options), policy::SnapshotError) << "checksum and test vector";
  // A network for another action-history length than the environment's.
  options.environment.set_action_history_length(16);
  EXPECT_THROW(run_benchmark(hover_snapshot(), options), policy::SnapshotError);
}

}  // namespace
}  // namespace l2f::evaluator
