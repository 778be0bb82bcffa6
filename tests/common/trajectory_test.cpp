// Figure-eight reference, tracking errors and the tracking protocol (FACTS.md sections 5, 9).
#include "l2f/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "l2f/config.hpp"

namespace l2f {
namespace {

TEST(FigureEight, PositionAtKnownPhases) {
  FigureEight f;
  f.interval_s = 4.0;
  f.ramp_s = 0.0;  // progress = t / 4 exactly
  // progress 0: theta = pi/2 -> (0, 0); 1/4: theta = pi -> (-1, 0); 1/8: theta = 3 pi / 4 ->
  // (-sqrt(2)/2, -1/2); 1/2: theta = 3 pi / 2 -> (0, 0); 3/4: theta = 2 pi -> (1, 0); 7/8:
  // theta = pi / 4 -> (sqrt(2)/2, 1/2).
  const struct {
    double t, x, y;
  } cases[] = {{0.0, 0.0, 0.0}, {1.0, -1.0, 0.0}, {0.5, -std::sqrt(0.5), -0.5}, {2.0, 0.0, 0.0}, {3.0, 1.0, 0.0},
               {3.5, std::sqrt(0.5), 0.5}, {4.0, 0.0, 0.0}};
  for (const auto& c : cases) {
    const auto p = f.at(c.t).position_m;
    EXPECT_NEAR(p[0], c.x, 1e-12) << "x at t = " << c.t;
    EXPECT_NEAR(p[1], c.y, 1e-12) << "y at t = " << c.t;
    EXPECT_EQ(p[2], 0.0);
  }
  // 2 m x 1 m: the extremes over a cycle.
  double max_x = 0, max_y = 0;
  for (int k = 0; k < 4000; ++k) {
    const auto p = f.at(k * 1e-3).position_m;
    max_x = std::max(max_x, std::abs(p[0]));
    max_y = std::max(max_y, std::abs(p[1]));
  }
  EXPECT_NEAR(max_x, 1.0, 1e-6);
  EXPECT_NEAR(max_y, 0.5, 1e-6);
}

TEST(FigureEight, CentreAndScaleShiftTheCurve) {
  FigureEight f;
  f.ramp_s = 0;
  f.interval_s = 4;
  f.scale_m = 2;
  f.center_m = {0.5, -1, 1.2};
  const auto p = f.at(1.0).position_m;
  EXPECT_NEAR(p[0], 0.5 - 2.0, 1e-12);
  EXPECT_NEAR(p[1], -1.0, 1e-12);
  EXPECT_NEAR(p[2], 1.2, 1e-12);
}

TEST(FigureEight, VelocityIsTheDerivativeOfPosition) {
  for (double interval : {5.5, 15.0}) {
    FigureEight f;
    f.interval_s = interval;
    const double h = 1e-6;
    // During the ramp, at its end (continuous rate) and after it.
    for (double t : {0.3, 1.0, 1.7, 2.0 + 2 * h, 2.5, 4.9, 10.0}) {
      const auto v = f.at(t).velocity_mps;
      const auto a = f.at(t - h).position_m, b = f.at(t + h).position_m;
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(v[i], (b[i] - a[i]) / (2 * h), 1e-6) << "axis " << i << " at t = " << t << ", interval " << interval;
    }
  }
}

TEST(FigureEight, SpeedRampsLinearlyOverTwoSeconds) {
  FigureEight f;
  f.interval_s = 5.5;
  EXPECT_EQ(f.progress_rate_hz(0.0), 0.0);
  EXPECT_NEAR(f.progress_rate_hz(0.5), 0.25 / 5.5, 1e-12);
  EXPECT_NEAR(f.progress_rate_hz(1.0), 0.5 / 5.5, 1e-12);
  EXPECT_NEAR(f.progress_rate_hz(2.0), 1.0 / 5.5, 1e-12);
  EXPECT_NEAR(f.progress_rate_hz(7.0), 1.0 / 5.5, 1e-12);
  // The ramp covers half of what full speed would: progress(2) = 1 s worth.
  EXPECT_NEAR(f.progress(2.0), 1.0 / 5.5, 1e-12);
  EXPECT_NEAR(f.progress(2.0 + 5.5), 1.0 + 1.0 / 5.5, 1e-12);
  // Speed along the path at t = 0 is zero, and at full rate it is 2 pi |d(x,y)/dtheta| / interval.
  const auto v0 = f.at(0.0).velocity_mps;
  EXPECT_EQ(std::hypot(v0[0], v0[1]), 0.0);
  const auto v = f.at(2.0 + 5.5 / 4).velocity_mps;  // theta = 2 pi (1/5.5 + 1/4) + pi/2
  const double theta = 2 * std::numbers::pi * (1.0 / 5.5 + 0.25) + std::numbers::pi / 2;
  const double w = 2 * std::numbers::pi / 5.5;
  EXPECT_NEAR(v[0], -std::sin(theta) * w, 1e-12);
  EXPECT_NEAR(v[1], std::cos(2 * theta) * w, 1e-12);
}

TEST(TrackingErrors, OnTheReferenceIsZero) {
  FigureEight f;
  std::vector<std::array<double, 3>> path;
  for (int k = 0; k < 1300; ++k) path.push_back(f.at(k * 0.01).position_m);
  const auto e = tracking_errors(path, path, 200);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->rmse_m, 0.0);
  EXPECT_EQ(e->rmse_xy_m, 0.0);
  EXPECT_EQ(e->max_error_m, 0.0);
  EXPECT_EQ(e->samples, 1100u);
}

TEST(TrackingErrors, ConstantOffsetGivesTheOffsetAndZCountsOnlyInRmse) {
  FigureEight f;
  std::vector<std::array<double, 3>> reference, offset_xy, offset_z, offset_both;
  for (int k = 0; k < 1300; ++k) {
    const auto p = f.at(k * 0.01).position_m;
    reference.push_back(p);
    offset_xy.push_back({p[0] + 0.06, p[1] - 0.08, p[2]});  // 0.1 m in the plane
    offset_z.push_back({p[0], p[1], p[2] + 0.1});
    offset_both.push_back({p[0] + 0.1, p[1], p[2] - 0.1});
  }
  const auto xy = tracking_errors(offset_xy, reference, 200);
  EXPECT_NEAR(xy->rmse_m, 0.1, 1e-12);
  EXPECT_NEAR(xy->rmse_xy_m, 0.1, 1e-12);
  EXPECT_NEAR(xy->max_error_m, 0.1, 1e-12);
  const auto z = tracking_errors(offset_z, reference, 200);
  EXPECT_NEAR(z->rmse_m, 0.1, 1e-12) << "z is part of e";
  EXPECT_NEAR(z->rmse_xy_m, 0.0, 1e-12) << "z is not part of e_xy";
  const auto both = tracking_errors(offset_both, reference, 0);
  EXPECT_NEAR(both->rmse_m, 0.1 * std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(both->rmse_xy_m, 0.1, 1e-12);
}

TEST(TrackingErrors, OnlyTheWindowCounts) {
  std::vector<std::array<double, 3>> reference(10, {0, 0, 0}), flown(10, {0, 0, 0});
  for (int k = 0; k < 5; ++k) flown[static_cast<std::size_t>(k)] = {3, 0, 0};  // before the window
  flown[7] = {0, 0.4, 0};
  const auto e = tracking_errors(flown, reference, 5);
  EXPECT_NEAR(e->rmse_m, std::sqrt(0.16 / 5), 1e-12);
  EXPECT_NEAR(e->max_error_m, 0.4, 1e-12);
  EXPECT_FALSE(tracking_errors(flown, reference, 10).has_value()) << "empty window";
}

TEST(OffsetObservation, SubtractsAndClipsPositionAndVelocityOnly) {
  std::vector<float> obs(layout::kActorObservationSize);
  for (std::size_t i = 0; i < obs.size(); ++i) obs[i] = 0.01f * static_cast<float>(i);
  const std::vector<float> before = obs;
  obs[0] = 0.2f;
  obs[1] = 1.5f;
  obs[2] = -0.1f;
  obs[layout::kLinearVelocity + 0] = 0.5f;
  obs[layout::kLinearVelocity + 1] = -3.0f;
  obs[layout::kLinearVelocity + 2] = 4.0f;
  ReferencePoint ref;
  ref.position_m = {0.1, 0.2, 0.8};
  ref.velocity_mps = {1.0, 0.5, 0.0};
  offset_observation(obs.data(), ref, 0.6, 2.0);
  EXPECT_NEAR(obs[0], 0.1f, 1e-6);
  EXPECT_NEAR(obs[1], 0.6f, 1e-6) << "1.3 clipped to 0.6";
  EXPECT_NEAR(obs[2], -0.6f, 1e-6) << "-0.9 clipped to -0.6";
  EXPECT_NEAR(obs[layout::kLinearVelocity + 0], -0.5f, 1e-6);
  EXPECT_NEAR(obs[layout::kLinearVelocity + 1], -2.0f, 1e-6) << "-3.5 clipped";
  EXPECT_NEAR(obs[layout::kLinearVelocity + 2], 2.0f, 1e-6) << "4 clipped";
  for (int i = layout::kRotation; i < layout::kLinearVelocity; ++i) EXPECT_EQ(obs[i], before[i]) << "index " << i;
  for (int i = layout::kAngularVelocity; i < layout::kActorObservationSize; ++i)
    EXPECT_EQ(obs[i], before[i]) << "index " << i;
}

BatchPolicy constant_policy(float action) {
  return [action](const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions) {
    actions.setConstant(4, observations.cols(), action);
  };
}

TEST(TrackFigureEight, HoveringInPlaceIsTerminatedWhenTheReferenceLeavesTheBox) {
  // The exact hover action keeps the quadrotor at the origin; the run ends at the first step
  // whose reference is more than 0.6 m away on some axis (FACTS section 9). At 5.5 s per cycle
  // that happens during the ramp (no window, no errors), at 15 s after it.
  const config::EnvironmentConfig environment;
  const float hover = QuadrotorParameters<float>{}.hover_throttle();
  for (double interval : {5.5, 15.0}) {
    TrackingOptions options;
    options.interval_s = interval;
    const auto r = track_figure_eight(environment, constant_policy(2 * hover - 1), options);
    FigureEight f;
    f.interval_s = interval;
    std::size_t expected = 0;
    for (std::size_t k = 1;; ++k) {
      const auto p = f.at(static_cast<double>(k) * 0.01).position_m;
      if (std::abs(p[0]) > 0.6 || std::abs(p[1]) > 0.6) {
        expected = k;
        break;
      }
    }
    EXPECT_TRUE(r.terminated) << "interval " << interval;
    EXPECT_EQ(r.termination, Termination::kPosition);
    // Float rounding of the hover may shift the crossing by a step.
    EXPECT_NEAR(static_cast<double>(r.flown_steps), static_cast<double>(expected), 1.0) << "interval " << interval;
    EXPECT_EQ(r.planned_steps, static_cast<std::size_t>(std::llround(100 * (2 + 2 * interval))));
    EXPECT_EQ(r.flown_m.size(), r.flown_steps + 1);
    EXPECT_EQ(r.errors.has_value(), interval > 10) << "window reached only on the slow figure";
    EXPECT_NEAR(r.flown_m.back()[2], 0.0, 1e-3) << "hover holds altitude";
  }
}

TEST(TrackFigureEight, StartsAtHoverWithTheHoverActionHistoryAndSeesOffsets) {
  const config::EnvironmentConfig environment;
  const float hover = QuadrotorParameters<float>{}.hover_throttle();
  std::vector<Eigen::MatrixXf> seen;
  const BatchPolicy recorder = [&](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    seen.push_back(obs);
    actions.setConstant(4, obs.cols(), 2 * hover - 1);
  };
  TrackingOptions options;
  options.interval_s = 15;
  options.cycles = 0;
  const auto r = track_figure_eight(environment, recorder, options);
  EXPECT_FALSE(r.terminated) << "within the ramp the reference stays near the origin";
  ASSERT_EQ(seen.size(), 200u);
  for (int i = layout::kActionHistory; i < layout::kActorObservationSize; ++i)
    EXPECT_NEAR(seen[0](i, 0), 0.328834f, 1e-5) << "history slot " << i;
  FigureEight f;
  f.interval_s = 15;
  const auto ref = f.at(1.5);
  // Noise std 0.001 m and 0.002 m/s: the observed offsets are the negated reference.
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(seen[150](i, 0), -ref.position_m[i], 6e-3) << "position offset axis " << i;
    EXPECT_NEAR(seen[150](layout::kLinearVelocity + i, 0), -ref.velocity_mps[i], 1.2e-2) << "velocity axis " << i;
  }
  ASSERT_TRUE(r.errors.has_value()) << "the window holds the last sample";
  EXPECT_EQ(r.errors->samples, 1u);
}

TEST(TrackFigureEight, BadOptionsAreClearErrors) {
  const config::EnvironmentConfig environment;
  TrackingOptions options;
  options.interval_s = 0;
  EXPECT_THROW(track_figure_eight(environment, constant_policy(0), options), std::invalid_argument);
  options.interval_s = 5.5;
  options.cycles = -1;
  EXPECT_THROW(track_figure_eight(environment, constant_policy(0), options), std::invalid_argument);
}

TEST(TrackingJson, HoldsTheFieldsAndParses) {
  const config::EnvironmentConfig environment;
  TrackingOptions options;
  options.cycles = 0;
  const auto j = to_json(track_figure_eight(environment, constant_policy(-1), options));
  for (const char* key : {"rmse_m", "rmse_xy_m", "max_error_m", "terminated", "termination", "t_s", "flown_m",
                          "reference_m", "interval_s", "cycles"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(j["terminated"].get<bool>()) << "motors off falls out of the box";
  EXPECT_TRUE(j["rmse_m"].is_null()) << "fell before the window";
  EXPECT_EQ(j["flown_m"]["x"].size(), j["t_s"].size());
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j);
}

}  // namespace
}  // namespace l2f
