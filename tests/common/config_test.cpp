// Configuration tests: defaults equal the paper's run, bad input names the field and the value.
#include "l2f/config.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

namespace l2f {
namespace {

std::string error_of(const std::string& text) {
  try {
    config::validate(config::parse_text(text));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, DefaultsArePaperValues) {
  const config::RunConfig c;
  EXPECT_DOUBLE_EQ(c.environment().dynamics().mass_kg(), 0.027);
  EXPECT_DOUBLE_EQ(c.environment().termination().position_error_integral_threshold(), 0.6);
  EXPECT_TRUE(c.environment().termination().error_integral_termination());
  EXPECT_EQ(c.environment().termination().position_integrand(), config::NORM);
  EXPECT_EQ(c.td3().batch_size(), 256u);
  EXPECT_EQ(c.td3().critic_warmup_steps(), 15000u);
  EXPECT_EQ(c.total_steps(), 1000000u);
  EXPECT_NO_THROW(config::validate(c));
}

TEST(Config, PaperTextprotoEqualsSchemaDefaults) {
  const auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  EXPECT_EQ(config::environment_hash(paper.environment()), config::environment_hash(config::EnvironmentConfig{}))
      << "deploy/configs/paper.textproto must define the schema-default environment";
  EXPECT_TRUE(paper.environment().termination().error_integral_termination());
}

TEST(Config, HashSeesEveryChange) {
  config::EnvironmentConfig a, b;
  b.mutable_dynamics()->set_mass_kg(0.027);  // explicitly the default: same environment
  EXPECT_EQ(config::environment_hash(a), config::environment_hash(b));
  b.mutable_termination()->set_position_limit_m(0.5);
  EXPECT_NE(config::environment_hash(a), config::environment_hash(b));
}

TEST(Config, OutOfRangeValuesNameTheField) {
  const std::string mass = error_of("environment { dynamics { mass_kg: -1 } }");
  EXPECT_NE(mass.find("environment.dynamics.mass_kg"), std::string::npos) << mass;
  EXPECT_NE(mass.find("-1"), std::string::npos) << mass;
  const std::string dt = error_of("environment { dynamics { dt_s: 0 } }");
  EXPECT_NE(dt.find("environment.dynamics.dt_s"), std::string::npos) << dt;
  const std::string threshold = error_of("environment { termination { position_error_integral_threshold: -0.5 } }");
  EXPECT_NE(threshold.find("position_error_integral_threshold"), std::string::npos) << threshold;
  const std::string limit = error_of("environment { termination { position_limit_m: 0 } }");
  EXPECT_NE(limit.find("position_limit_m"), std::string::npos) << limit;
  const std::string discount = error_of("td3 { discount: 1.5 }");
  EXPECT_NE(discount.find("td3.discount"), std::string::npos) << discount;
  const std::string noise_fraction = error_of("td3 { final_target_policy_noise_fraction: 1.5 }");
  EXPECT_NE(noise_fraction.find("td3.final_target_policy_noise_fraction"), std::string::npos) << noise_fraction;
  const std::string noise_decay =
      error_of("td3 { target_policy_noise_decay_start_steps: 500 target_policy_noise_decay_end_steps: 500 }");
  EXPECT_NE(noise_decay.find("td3.target_policy_noise_decay_end_steps"), std::string::npos) << noise_decay;
  for (const char* fraction : {"-0.1", "1.5", "nan"}) {
    const std::string e = error_of(std::string("td3 { final_exploration_noise_fraction: ") + fraction + " }");
    EXPECT_NE(e.find("td3.final_exploration_noise_fraction"), std::string::npos) << "fraction " << fraction << ": " << e;
  }
  const std::string exploration_decay =
      error_of("td3 { exploration_noise_decay_start_steps: 900 exploration_noise_decay_end_steps: 300 }");
  EXPECT_NE(exploration_decay.find("td3.exploration_noise_decay_end_steps"), std::string::npos) << exploration_decay;
  const std::string probability = error_of("environment { initial_state { hover_start_probability: 2 } }");
  EXPECT_NE(probability.find("hover_start_probability"), std::string::npos) << probability;
  for (const char* grace : {"-0.1", "5", "nan"}) {
    const std::string e = error_of(std::string("environment { termination { error_integral_grace_s: ") + grace + " } }");
    EXPECT_NE(e.find("termination.error_integral_grace_s"), std::string::npos) << "grace " << grace << ": " << e;
  }
  for (const char* shares : {"update_shares: 0", "batch_size: 8 update_shares: 9"}) {
    const std::string e = error_of(std::string("td3 { ") + shares + " }");
    EXPECT_NE(e.find("td3.update_shares"), std::string::npos) << shares << ": " << e;
  }
  for (const char* fraction : {"-0.1", "1.5", "nan"}) {
    const std::string e = error_of(std::string("td3 { recent_sample_fraction: ") + fraction + " }");
    EXPECT_NE(e.find("td3.recent_sample_fraction"), std::string::npos) << fraction << ": " << e;
  }
  for (const char* recent : {"recent_sample_fraction: 0.5 recent_sample_window_steps: 0",
                             "recent_sample_fraction: 0.5 replay_capacity: 1000 recent_sample_window_steps: 1001"}) {
    const std::string e = error_of(std::string("td3 { ") + recent + " }");
    EXPECT_NE(e.find("td3.recent_sample_window_steps"), std::string::npos) << recent << ": " << e;
  }
  EXPECT_EQ(error_of("td3 { replay_capacity: 1000 }"), "")
      << "the default window (150,000 steps) is not checked while recent_sample_fraction is 0";
  for (const char* window : {"0", "1048577"}) {
    const std::string e = error_of(std::string("service { transition_steps_in_flight: ") + window + " }");
    EXPECT_NE(e.find("service.transition_steps_in_flight"), std::string::npos) << "window " << window << ": " << e;
  }
}

// td3.final_exploration_noise_fraction: the acting policy's noise std falls linearly between
// its decay steps and is the paper's constant 0.3 by default.
TEST(Config, ExplorationNoiseScheduleIsLinearBetweenItsStepsAndConstantByDefault) {
  config::Td3Config td3;
  for (std::uint64_t step : {0ull, 450000ull, 7000000ull})
    EXPECT_EQ(config::scheduled_exploration_noise_std(td3, step), 0.3) << "paper default at step " << step;
  td3.set_final_exploration_noise_fraction(0.25);
  td3.set_exploration_noise_decay_start_steps(300000);
  td3.set_exploration_noise_decay_end_steps(900000);
  EXPECT_DOUBLE_EQ(config::scheduled_exploration_noise_std(td3, 0), 0.3);
  EXPECT_DOUBLE_EQ(config::scheduled_exploration_noise_std(td3, 300000), 0.3);
  EXPECT_DOUBLE_EQ(config::scheduled_exploration_noise_std(td3, 450000), 0.3 * (1 - 0.75 * 0.25));
  EXPECT_DOUBLE_EQ(config::scheduled_exploration_noise_std(td3, 900000), 0.3 * 0.25);
  EXPECT_DOUBLE_EQ(config::scheduled_exploration_noise_std(td3, 2000000), 0.3 * 0.25);
}

TEST(Config, ErrorIntegralGraceBecomesSteps) {
  config::EnvironmentConfig e;
  EXPECT_EQ(environment_parameters<float>(e).termination.error_integral_grace_steps, 0u) << "the paper has none";
  e.mutable_termination()->set_error_integral_grace_s(1.0);
  EXPECT_EQ(environment_parameters<float>(e).termination.error_integral_grace_steps, 100u) << "1 s at dt 0.01 s";
  EXPECT_NO_THROW(config::validate(e));
  // The grace period is hashed only when set: environments without one keep their earlier hash
  // (tests/data policies were saved before the field existed).
  config::EnvironmentConfig zero;
  zero.mutable_termination()->set_error_integral_grace_s(0);
  EXPECT_EQ(config::environment_hash(zero), config::environment_hash(config::EnvironmentConfig{}));
  EXPECT_NE(config::environment_hash(e), config::environment_hash(config::EnvironmentConfig{}));
}

// continue_after_error_integral_termination reaches the environment, and is hashed only when on:
// the paper's environment (false) keeps the hash its saved policies carry.
TEST(Config, ContinuingAfterAnErrorIntegralReachesTheEnvironmentAndIsHashedOnlyWhenOn) {
  config::EnvironmentConfig e;
  EXPECT_FALSE(environment_parameters<float>(e).termination.continue_after_error_integral_termination) << "the paper";
  config::EnvironmentConfig off;
  off.mutable_termination()->set_continue_after_error_integral_termination(false);
  EXPECT_EQ(config::environment_hash(off), config::environment_hash(e));
  e.mutable_termination()->set_continue_after_error_integral_termination(true);
  EXPECT_TRUE(environment_parameters<float>(e).termination.continue_after_error_integral_termination);
  EXPECT_NE(config::environment_hash(e), config::environment_hash(off));
}

TEST(Config, UnknownFieldAndWrongTypeAreParseErrors) {
  const std::string unknown = error_of("environment { dynamics { mass_gram: 27 } }");
  EXPECT_NE(unknown.find("mass_gram"), std::string::npos) << unknown;
  const std::string type = error_of("environment { dynamics { mass_kg: \"heavy\" } }");
  EXPECT_NE(type.find("mass_kg"), std::string::npos) << type;
  const std::string enum_value = error_of("environment { termination { position_integrand: CUBED } }");
  EXPECT_NE(enum_value.find("CUBED"), std::string::npos) << enum_value;
}

TEST(Config, MissingFileIsAClearError) {
  try {
    config::load_file("/nonexistent/l2f.textproto");
    FAIL() << "no error for a missing file";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/l2f.textproto"), std::string::npos) << e.what();
  }
}

TEST(Config, EnvironmentParametersFollowTheConfig) {
  auto c = config::parse_text(
      "environment { dynamics { mass_kg: 0.03 dt_s: 0.005 } termination { position_integrand: SQUARED_NORM "
      "position_error_integral_threshold: 1 } reward { zero_on_termination: true } }");
  config::validate(c);
  const auto P = environment_parameters<double>(c.environment());
  EXPECT_DOUBLE_EQ(P.dynamics.mass_kg, 0.03);
  EXPECT_DOUBLE_EQ(P.dt_s, 0.005);
  EXPECT_EQ(P.dynamics.position_integrand, ErrorIntegrand::kSquaredNorm);
  EXPECT_DOUBLE_EQ(P.termination.position_error_integral_threshold, 1.0);
  EXPECT_TRUE(P.zero_reward_on_termination);
  const auto E = evaluation_parameters<double>(c.environment());
  EXPECT_FALSE(E.termination.error_integral_termination) << "evaluation uses box limits only (FACTS 9)";
  EXPECT_DOUBLE_EQ(E.initial_state.hover_start_probability, 0.0);
  EXPECT_DOUBLE_EQ(E.dynamics.mass_kg, 0.03) << "evaluation keeps the trained dynamics";
}

TEST(Config, RandomizationRangesAndTheMotorFallingConstantAreChecked) {
  const std::string reversed = error_of("environment { dynamics_randomization { mass_scale_min: 1.2 mass_scale_max: 1.1 } }");
  EXPECT_NE(reversed.find("environment.dynamics_randomization.mass_scale_max"), std::string::npos) << reversed;
  const std::string zero = error_of("environment { dynamics_randomization { thrust_scale_min: 0 } }");
  EXPECT_NE(zero.find("thrust_scale_min"), std::string::npos) << zero;
  const std::string half = error_of("environment { dynamics_randomization { initial_throttle_min: 0.5 } }");
  EXPECT_NE(half.find("initial_throttle_max"), std::string::npos) << half;
  const std::string throttle =
      error_of("environment { dynamics_randomization { initial_throttle_min: 0.5 initial_throttle_max: 1.5 } }");
  EXPECT_NE(throttle.find("initial_throttle_max"), std::string::npos) << throttle;
  const std::string falling = error_of("environment { dynamics { motor_falling_time_constant_s: -0.1 } }");
  EXPECT_NE(falling.find("motor_falling_time_constant_s"), std::string::npos) << falling;
  EXPECT_EQ(error_of("environment { dynamics_randomization { mass_scale_min: 0.9 mass_scale_max: 1.3 "
                     "initial_throttle_min: 0.5 initial_throttle_max: 0.85 } }"),
            "");
  // One time constant unless the falling one is set; setting the rising one moves both.
  auto P = environment_parameters<double>(config::parse_text("environment { dynamics { motor_time_constant_s: 0.05 } }").environment());
  EXPECT_DOUBLE_EQ(P.dynamics.motor_falling_time_constant_s, 0.05);
  P = environment_parameters<double>(
      config::parse_text("environment { dynamics { motor_time_constant_s: 0.05 motor_falling_time_constant_s: 0.2 } }")
          .environment());
  EXPECT_DOUBLE_EQ(P.dynamics.motor_time_constant_s, 0.05);
  EXPECT_DOUBLE_EQ(P.dynamics.motor_falling_time_constant_s, 0.2);
}

TEST(Config, ValidationAirframesAreCheckedAsDynamics) {
  const std::string bad = error_of("selection { validation_airframes { mass_kg: 0.03 } validation_airframes { mass_kg: -1 } }");
  EXPECT_NE(bad.find("selection.validation_airframes[1].dynamics.mass_kg"), std::string::npos) << bad;
  EXPECT_EQ(error_of("selection { validation_airframes { mass_kg: 0.0306 motor_falling_time_constant_s: 0.25 } }"), "");
}

TEST(Config, SurvivalFloorsAreRatesAndTheAirframeFloorNeedsAnAirframe) {
  EXPECT_NE(error_of("selection { min_survival_rate: 1.5 }").find("selection.min_survival_rate = 1.5"), std::string::npos)
      << error_of("selection { min_survival_rate: 1.5 }");
  EXPECT_NE(error_of("selection { min_survival_rate: nan }").find("selection.min_survival_rate"), std::string::npos);
  const std::string lonely = error_of("selection { min_airframe_survival_rate: 0.96 }");
  EXPECT_NE(lonely.find("selection.min_airframe_survival_rate = 0.96"), std::string::npos) << lonely;
  EXPECT_NE(lonely.find("validation_airframes is empty"), std::string::npos) << lonely;
  EXPECT_EQ(error_of("selection { min_survival_rate: 0.99 min_airframe_survival_rate: 0.96 "
                     "validation_airframes { mass_kg: 0.0306 } }"),
            "");
}

// deploy/airframes/crazyflie-heavy.textproto is FACTS section 10's airframe: its hover throttle
// (4 f(u) = m g) and thrust-to-weight ratio are the ones FACTS states; crazyflie-2024 is the
// paper's (the schema defaults).
TEST(Config, AirframeFilesAreTheFactsAirframes) {
  const auto dir = std::string(L2F_SOURCE_DIR) + "/deploy/airframes/";
  config::EnvironmentConfig heavy, paper;
  *heavy.mutable_dynamics() = config::load_airframe_file(dir + "crazyflie-heavy.textproto");
  *paper.mutable_dynamics() = config::load_airframe_file(dir + "crazyflie-2024.textproto");
  const auto H = environment_parameters<double>(heavy).dynamics;
  EXPECT_NEAR(H.hover_throttle(), 0.80613, 5e-5);
  const double thrust_at_full = H.thrust_coefficients_n[0] + H.thrust_coefficients_n[1] + H.thrust_coefficients_n[2];
  EXPECT_NEAR(4 * thrust_at_full / (H.mass_kg * H.gravity_mps2), 1.47, 0.005) << "thrust-to-weight";
  EXPECT_DOUBLE_EQ(H.motor_time_constant_s, 0.0554545);
  EXPECT_DOUBLE_EQ(H.motor_falling_time_constant_s, 0.2493939);
  EXPECT_EQ(config::environment_hash(paper), config::environment_hash(config::EnvironmentConfig{}))
      << "crazyflie-2024.textproto must be the paper's airframe";
  try {
    config::load_airframe_file(dir + "../configs/paper.textproto");
    FAIL() << "a run config is not an airframe file";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("paper.textproto"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace l2f
