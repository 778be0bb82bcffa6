#include "l2f/idl/run_config.hpp"

#include "l2f/config.hpp"
#include "l2f/dds/sample.hpp"
#include "wire_checks.hpp"

namespace l2f::idl {

using detail::reject;

void to_wire(const std::string& run_id, const config::RunConfig& run_config, l2f_wire_RunConfiguration& wire) {
  dds::assign_string(wire.run_id, run_id);
  dds::assign_string(wire.run_config_text, config::to_text(run_config));
  wire.environment_hash = config::environment_hash(run_config.environment());
}

RejectionOr from_wire(const l2f_wire_RunConfiguration& wire, RunConfiguration& configuration) {
  if (wire.run_id == nullptr || *wire.run_id == '\0') return reject("empty_run_id", "run_id is empty");
  config::RunConfig run_config;
  try {
    run_config = config::parse_text(detail::string_or_empty(wire.run_config_text), "run configuration topic");
  } catch (const std::exception& error) {
    return reject("config_parse", error.what());
  }
  try {
    config::validate(run_config);
  } catch (const std::exception& error) {
    return reject("config_invalid", error.what());
  }
  const std::uint64_t hash = config::environment_hash(run_config.environment());
  if (hash != wire.environment_hash)
    return reject("environment_hash_mismatch", "carried " + std::to_string(wire.environment_hash) +
                                                   ", hash of the carried environment " + std::to_string(hash));
  configuration.run_id = wire.run_id;
  configuration.run_config = std::move(run_config);
  configuration.environment_hash = hash;
  return std::nullopt;
}

}  // namespace l2f::idl
