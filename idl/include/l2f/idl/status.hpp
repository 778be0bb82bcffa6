// Heartbeats (topic l2f/status, idl/status.idl) <-> a plain record.
#pragma once

#include <cstdint>
#include <string>

#include "l2f/idl/rejection.hpp"
#include "status.h"

namespace l2f::idl {

struct Status {
  std::string role;   // "learner", "actor", "evaluator", "monitor"
  std::string id;
  std::string state;  // e.g. "waiting_for_policy", "running", "stopping"
  std::uint64_t policy_version = 0;
  std::uint64_t step = 0;
  double time_s = 0;              // [s since the Unix epoch]
  double heartbeat_period_s = 1;  // [s]
  std::uint32_t process_id = 0;
  std::string host;
};

void to_wire(const Status& status, l2f_wire_Status& wire);
// Rejections: empty_role, non_finite (time_s), bad_heartbeat_period (not finite and > 0).
RejectionOr from_wire(const l2f_wire_Status& wire, Status& status);

}  // namespace l2f::idl
