// The evaluation protocol's statistics (FACTS.md section 9) on synthetic episodes whose moments are
// known, and their JSON.
#include "l2f/evaluation.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "l2f/config.hpp"

namespace l2f {
namespace {

TEST(SummarizeEpisodes, SyntheticRolloutsGiveTheirMoments) {
  // Episode 0 survives 4 steps at (0.1, 0.2, 0) then (0.3, -0.2, 0) alternating; episode 1 is
  // terminated after 2 steps at (0, 0, 0.5).
  EpisodeRecord survivor;
  for (int k = 0; k < 4; ++k) {
    survivor.position_m.push_back(k % 2 == 0 ? std::array<float, 3>{0.1f, 0.2f, 0.0f}
                                             : std::array<float, 3>{0.3f, -0.2f, 0.0f});
    survivor.speed_mps.push_back(1.0f);
  }
  EpisodeRecord fallen;
  fallen.position_m = {{0.0f, 0.0f, 0.5f}, {0.0f, 0.0f, 0.5f}};
  fallen.speed_mps = {4.0f, 4.0f};
  fallen.termination = Termination::kPosition;
  const auto r = summarize_episodes({survivor, fallen}, 4, true);
  EXPECT_DOUBLE_EQ(r.survival_rate, 0.5);
  EXPECT_DOUBLE_EQ(r.mean_episode_steps, 3.0);
  // x: 0.1, 0.3, 0.1, 0.3, 0, 0 -> mean 0.8 / 6; y: 0.2, -0.2, 0.2, -0.2, 0, 0 -> mean 0.
  const double mx = 0.8 / 6, var_x = (2 * 0.01 + 2 * 0.09) / 6 - mx * mx, var_y = 4 * 0.04 / 6;
  EXPECT_NEAR(r.xy_mean[0], mx, 1e-7);
  EXPECT_NEAR(r.xy_mean[1], 0.0, 1e-7);
  EXPECT_NEAR(r.xy_cov[0], var_x, 1e-7);
  EXPECT_NEAR(r.xy_cov[1], (2 * 0.02 - 2 * 0.06) / 6 - 0.0, 1e-7) << "cov xy";
  EXPECT_NEAR(r.xy_cov[2], var_y, 1e-7);
  EXPECT_NEAR(r.xy_std[0], std::sqrt(var_x), 1e-7);
  EXPECT_NEAR(r.mean_speed_mps, 12.0 / 6, 1e-7);
  const double mean_squared = (2 * 0.05 + 2 * 0.13 + 2 * 0.25) / 6;
  EXPECT_NEAR(r.position_rmse_m, std::sqrt(mean_squared), 1e-7);
  ASSERT_TRUE(r.final_position_error_m.has_value());
  EXPECT_NEAR(*r.final_position_error_m, (std::sqrt(0.05) + std::sqrt(0.13)) / 2, 1e-7)
      << "only the survivor's last (here: all 4) steps count";
  EXPECT_EQ(r.termination_counts.at("none"), 1);
  EXPECT_EQ(r.termination_counts.at("position"), 1);
}

TEST(SummarizeEpisodes, FinalErrorUsesTheLast100Steps) {
  EpisodeRecord e;
  for (int k = 0; k < 500; ++k) {
    e.position_m.push_back({k < 400 ? 0.5f : 0.1f, 0.0f, 0.0f});
    e.speed_mps.push_back(0.0f);
  }
  const auto r = summarize_episodes({e}, 500, false);
  ASSERT_TRUE(r.final_position_error_m.has_value());
  EXPECT_NEAR(*r.final_position_error_m, 0.1, 1e-6);
  EXPECT_TRUE(r.trajectories_m.empty());
}

TEST(EvaluationJson, HoldsEveryFieldAndNullForAMissingFinalError) {
  EpisodeRecord fallen;
  fallen.position_m = {{0.0f, 0.0f, 0.7f}};
  fallen.speed_mps = {1.0f};
  fallen.termination = Termination::kPosition;
  const auto j = to_json(summarize_episodes({fallen}, 500, true));
  for (const char* key : {"episodes", "survival_rate", "mean_episode_steps", "position_rmse_m",
                          "final_position_error_m", "xy_mean", "xy_std", "xy_cov", "mean_speed_mps", "episode_steps",
                          "termination_counts", "trajectories_m"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(j["final_position_error_m"].is_null());
  EXPECT_EQ(j["xy_cov"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["trajectories_m"][0]["z"][0].get<double>(), 0.7);
  const auto parsed = nlohmann::json::parse(j.dump());
  EXPECT_EQ(parsed, j);
}

}  // namespace
}  // namespace l2f
