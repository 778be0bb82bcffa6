// Run configuration (topic l2f/run_config, idl/run_config.idl) <-> l2f.config.RunConfig.
#pragma once

#include <cstdint>
#include <string>

#include "config.pb.h"
#include "l2f/idl/rejection.hpp"
#include "run_config.h"

namespace l2f::idl {

struct RunConfiguration {
  std::string run_id;
  config::RunConfig run_config;
  // l2f::config::environment_hash(run_config.environment()); filled in by from_wire.
  std::uint64_t environment_hash = 0;
  // The DDS participant (GUID text) that published it, i.e. the run's learner; filled in by the
  // DDS adapter that received it (empty when unknown).
  std::string publisher_participant;
};

// Sends the configuration as text format with the hash of its environment (computed here).
void to_wire(const std::string& run_id, const config::RunConfig& run_config, l2f_wire_RunConfiguration& wire);
// Rejections: empty_run_id, config_parse (not a RunConfig in text format), config_invalid
// (out of range, l2f::config::validate), environment_hash_mismatch (the carried hash is not
// the hash of the carried environment).
RejectionOr from_wire(const l2f_wire_RunConfiguration& wire, RunConfiguration& configuration);

}  // namespace l2f::idl
