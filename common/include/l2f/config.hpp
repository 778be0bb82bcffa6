// Reading, validating and converting the Protobuf run configuration (common/proto/config.proto).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include "config.pb.h"
#include "l2f/environment.hpp"

namespace l2f {

// A configuration that cannot be used: the message names the field and the value.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace config {

// Parses text format; unknown fields and wrong types are errors. Does not validate ranges.
RunConfig parse_text(const std::string& text, const std::string& source_name = "<text>");
// Reads, parses and validates a text-format file.
RunConfig load_file(const std::string& path);
// Reads, parses and validates an airframe file: a DynamicsConfig in text format (fields the file
// leaves unset take its preset's values), e.g. deploy/airframes/*.textproto.
DynamicsConfig load_airframe_file(const std::string& path);
// Throws ConfigError naming the first out-of-range field ("environment.dynamics.mass_kg = -1: ...").
void validate(const RunConfig& config);
void validate(const EnvironmentConfig& environment, const std::string& prefix = "environment");
// Text format of the config (what runs record next to their outputs).
std::string to_text(const RunConfig& config);
// FNV-1a 64 of the deterministic serialization of the environment, with every default filled
// in: two configs that define the same environment hash alike, so actors and learner can check
// they simulate the same thing.
std::uint64_t environment_hash(const EnvironmentConfig& environment);

// `value` falling linearly to value * final_fraction between environment steps start and end
// (end > start, validate), constant before and after: the schedules of config.proto's decays.
double linear_decay(double value, double final_fraction, std::uint64_t start, std::uint64_t end, std::uint64_t step);
// The exploration noise std of the acting policy at environment step `step`
// (td3.final_exploration_noise_fraction and its decay steps; td3.exploration_noise_std
// throughout by default). l2f-train's actor and the service's actors (at the training_step of
// the policy they fly) follow it.
double scheduled_exploration_noise_std(const Td3Config& td3, std::uint64_t step);

}  // namespace config

// The simulator's parameters for this environment (presets resolved, defaults applied).
template <typename T>
EnvironmentParameters<T> environment_parameters(const config::EnvironmentConfig& environment);

// The evaluation protocol's environment (FACTS section 9): the training dynamics, disturbance
// and noise, but the paper's initial-state ranges without hover starts and only the box,
// velocity and angular-velocity limits of FACTS section 3.
template <typename T>
EnvironmentParameters<T> evaluation_parameters(const config::EnvironmentConfig& environment);

extern template EnvironmentParameters<float> environment_parameters<float>(const config::EnvironmentConfig&);
extern template EnvironmentParameters<double> environment_parameters<double>(const config::EnvironmentConfig&);
extern template EnvironmentParameters<float> evaluation_parameters<float>(const config::EnvironmentConfig&);
extern template EnvironmentParameters<double> evaluation_parameters<double>(const config::EnvironmentConfig&);

}  // namespace l2f
