// The geometric baseline controller flies the evaluation protocols (FACTS.md section 9): the
// benchmarks' known-good policy.
#include "l2f/evaluator/geometric_controller.hpp"

#include <gtest/gtest.h>

#include <string>

#include "l2f/actor/evaluation.hpp"
#include "l2f/config.hpp"
#include "l2f/trajectory.hpp"

namespace l2f::evaluator {
namespace {

TEST(GeometricController, HoldsHoverFromThePaperStarts) {
  const config::EnvironmentConfig environment;
  const auto policy = geometric_controller(evaluation_parameters<float>(environment).dynamics);
  EvaluationOptions options;
  options.episodes = 100;
  const auto r = evaluate_policy(environment, policy, options);
  // About 1.5 % of the paper's starts (45 degrees of tilt turning away at 1 rad/s while flying
  // at the box) are lost: the controller does not compensate the motor lag.
  EXPECT_GE(r.survival_rate, 0.95) << "mean steps " << r.mean_episode_steps;
  ASSERT_TRUE(r.final_position_error_m.has_value());
  // The disturbance force (std m g / 20) against k_p = 16: about 0.03 m of steady offset per axis.
  EXPECT_LT(*r.final_position_error_m, 0.1);
  std::printf("hover: survival %.2f, rmse %.3f m, final %.3f m, xy std %.3f %.3f\n", r.survival_rate,
              r.position_rmse_m, *r.final_position_error_m, r.xy_std[0], r.xy_std[1]);
}

// On the heavier airframe (FACTS section 10: thrust-to-weight 1.47) a falling, tilted start
// needs full collective and full righting torque at once. Clipping each rotor then bends the
// torque and the controller loses nearly every start; torque-priority mixing keeps the torque
// and saves most of them.
TEST(GeometricController, TorquePriorityMixingKeepsTheHeavyAirframeFlying) {
  config::EnvironmentConfig environment;
  *environment.mutable_dynamics() =
      config::load_airframe_file(std::string(L2F_SOURCE_DIR) + "/deploy/airframes/crazyflie-heavy.textproto");
  const auto dynamics = evaluation_parameters<float>(environment).dynamics;
  GeometricControllerGains clipped, torque_priority;
  torque_priority.torque_priority = true;
  EvaluationOptions options;
  options.episodes = 100;
  const double clip_survival = evaluate_policy(environment, geometric_controller(dynamics, clipped), options).survival_rate;
  const double priority_survival =
      evaluate_policy(environment, geometric_controller(dynamics, torque_priority), options).survival_rate;
  EXPECT_GE(priority_survival, 0.7) << "torque-priority mixing, heavy airframe";
  EXPECT_GE(priority_survival, clip_survival + 0.5) << "clipped mixing survived " << clip_survival;
}

TEST(GeometricController, TracksTheFigureEight) {
  const config::EnvironmentConfig environment;
  const auto policy = geometric_controller(evaluation_parameters<float>(environment).dynamics);
  for (double interval : {15.0, 5.5}) {
    TrackingOptions options;
    options.interval_s = interval;
    const auto r = track_figure_eight(environment, policy, options);
    EXPECT_FALSE(r.terminated) << "interval " << interval;
    ASSERT_TRUE(r.errors.has_value());
    std::printf("tracking %.1f s: rmse %.3f m, xy %.3f m, max %.3f m\n", interval, r.errors->rmse_m,
                r.errors->rmse_xy_m, r.errors->max_error_m);
    EXPECT_LT(r.errors->rmse_m, interval > 10 ? 0.05 : 0.16) << "interval " << interval;
  }
}

}  // namespace
}  // namespace l2f::evaluator
