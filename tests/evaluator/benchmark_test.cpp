// run_benchmark on functions and on policy snapshots, the xy histogram, and snapshot checks.
#include "l2f/evaluator/benchmark.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "l2f/config.hpp"
#include "l2f/evaluator/geometric_controller.hpp"
#include "l2f/evaluator/snapshot_policy.hpp"

namespace l2f::evaluator {
namespace {

const float kHoverAction = 2 * QuadrotorParameters<float>{}.hover_throttle() - 1;

// One IDENTITY layer 146 -> 4 with zero weights: the constant hover action whatever it sees.
policy::PolicySnapshot hover_snapshot() {
  policy::PolicySnapshot s;
  s.set_run_id("test");
  s.set_policy_version(3);
  s.set_training_step(1000);
  s.set_observation_size(layout::kActorObservationSize);
  auto* layer = s.add_layers();
  layer->set_input_size(layout::kActorObservationSize);
  layer->set_output_size(4);
  layer->set_activation(policy::IDENTITY);
  for (int i = 0; i < 4 * layout::kActorObservationSize; ++i) layer->add_weights(0.0f);
  for (int i = 0; i < 4; ++i) layer->add_biases(kHoverAction);
  return s;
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
  EXPECT_TRUE(from_snapshot["policy"]["environment_hash_matches"].get<bool>()) << "no hash recorded: no mismatch";
  auto other = snapshot;
  other.set_environment_hash(config::environment_hash(options.environment) + 1);
  EXPECT_FALSE(run_benchmark(other, options)["policy"]["environment_hash_matches"].get<bool>());
}

TEST(SnapshotPolicy, RowMajorWeightsAndActivations) {
  // 146 -> 2 (tanh) -> 4 (identity): W0 row 0 reads p_x, row 1 reads v_z; W1 mixes them.
  policy::PolicySnapshot s;
  auto* l0 = s.add_layers();
  l0->set_input_size(layout::kActorObservationSize);
  l0->set_output_size(2);
  l0->set_activation(policy::TANH);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < layout::kActorObservationSize; ++c)
      l0->add_weights((r == 0 && c == 0) || (r == 1 && c == layout::kLinearVelocity + 2) ? 1.0f : 0.0f);
  l0->add_biases(0.0f);
  l0->add_biases(0.5f);
  auto* l1 = s.add_layers();
  l1->set_input_size(2);
  l1->set_output_size(4);
  l1->set_activation(policy::IDENTITY);
  const float w1[8] = {1, 0, 0, 1, 1, 1, 2, -1};  // rows: (1, 0), (0, 1), (1, 1), (2, -1)
  for (float w : w1) l1->add_weights(w);
  for (int i = 0; i < 4; ++i) l1->add_biases(0.1f * static_cast<float>(i));
  auto policy = snapshot_policy(s);
  Eigen::MatrixXf obs = Eigen::MatrixXf::Zero(layout::kActorObservationSize, 2), actions;
  obs(0, 0) = 0.3f;
  obs(layout::kLinearVelocity + 2, 1) = -0.2f;
  policy(obs, actions);
  ASSERT_EQ(actions.rows(), 4);
  ASSERT_EQ(actions.cols(), 2);
  const float h0 = std::tanh(0.3f), h1 = std::tanh(0.5f);
  EXPECT_NEAR(actions(0, 0), h0, 1e-6);
  EXPECT_NEAR(actions(1, 0), h1 + 0.1f, 1e-6);
  EXPECT_NEAR(actions(2, 0), h0 + h1 + 0.2f, 1e-6);
  EXPECT_NEAR(actions(3, 0), 2 * h0 - h1 + 0.3f, 1e-6);
  EXPECT_NEAR(actions(1, 1), std::tanh(0.3f) + 0.1f, 1e-6) << "second column: tanh(-0.2 + 0.5)";
  // The same snapshot with a correct and a wrong test vector.
  for (int i = 0; i < layout::kActorObservationSize; ++i) s.add_test_observation(obs(i, 0));
  for (int i = 0; i < 4; ++i) s.add_test_action(actions(i, 0));
  EXPECT_NO_THROW(snapshot_network(s));
  s.set_test_action(2, actions(2, 0) + 0.01f);
  EXPECT_THROW(snapshot_network(s), SnapshotError);
}

TEST(SnapshotPolicy, MalformedSnapshotsAreRejected) {
  EXPECT_THROW(snapshot_network(policy::PolicySnapshot{}), SnapshotError) << "no layers";
  auto s = hover_snapshot();
  s.mutable_layers(0)->mutable_weights()->RemoveLast();
  EXPECT_THROW(snapshot_network(s), SnapshotError) << "weight count";
  s = hover_snapshot();
  s.mutable_layers(0)->set_output_size(3);
  EXPECT_THROW(snapshot_network(s), SnapshotError) << "sizes";
  s = hover_snapshot();
  s.mutable_layers(0)->set_weights(5, std::nanf(""));
  EXPECT_THROW(snapshot_network(s), SnapshotError) << "NaN weight";
  s = hover_snapshot();
  s.set_observation_size(100);
  EXPECT_THROW(snapshot_network(s), SnapshotError) << "observation size";
  // A network for another action-history length than the environment's.
  BenchmarkOptions options;
  options.environment.set_action_history_length(16);
  EXPECT_THROW(run_benchmark(hover_snapshot(), options), SnapshotError);
}

TEST(ReadPolicySnapshot, MissingAndCorruptFilesAreClearErrors) {
  EXPECT_THROW(read_policy_snapshot("/nonexistent/policy.pb"), SnapshotError);
  const auto path = std::filesystem::temp_directory_path() / ("l2f_benchmark_test_" + std::to_string(::getpid()) + ".pb");
  {
    std::ofstream out(path, std::ios::binary);
    out << hover_snapshot().SerializeAsString();
  }
  EXPECT_EQ(read_policy_snapshot(path.string()).policy_version(), 3u);
  {
    std::ofstream out(path, std::ios::binary);
    out << "\xff\xff\xff garbage";
  }
  EXPECT_THROW(read_policy_snapshot(path.string()), SnapshotError);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace l2f::evaluator
