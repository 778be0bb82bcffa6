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
  const std::string probability = error_of("environment { initial_state { hover_start_probability: 2 } }");
  EXPECT_NE(probability.find("hover_start_probability"), std::string::npos) << probability;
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

}  // namespace
}  // namespace l2f
