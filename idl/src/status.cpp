#include "l2f/idl/status.hpp"

#include <cmath>

#include "l2f/dds/sample.hpp"
#include "wire_checks.hpp"

namespace l2f::idl {

using detail::reject;

void to_wire(const Status& status, l2f_wire_Status& wire) {
  dds::assign_string(wire.role, status.role);
  dds::assign_string(wire.id, status.id);
  dds::assign_string(wire.state, status.state);
  wire.policy_version = status.policy_version;
  wire.step = status.step;
  wire.time_s = status.time_s;
  wire.heartbeat_period_s = status.heartbeat_period_s;
  wire.process_id = status.process_id;
  dds::assign_string(wire.host, status.host);
}

RejectionOr from_wire(const l2f_wire_Status& wire, Status& status) {
  if (wire.role == nullptr || *wire.role == '\0') return reject("empty_role", "role is empty");
  if (!std::isfinite(wire.time_s)) return reject("non_finite", "time_s = " + std::to_string(wire.time_s));
  if (!std::isfinite(wire.heartbeat_period_s) || wire.heartbeat_period_s <= 0)
    return reject("bad_heartbeat_period", "heartbeat_period_s = " + std::to_string(wire.heartbeat_period_s));
  status.role = wire.role;
  status.id = detail::string_or_empty(wire.id);
  status.state = detail::string_or_empty(wire.state);
  status.policy_version = wire.policy_version;
  status.step = wire.step;
  status.time_s = wire.time_s;
  status.heartbeat_period_s = wire.heartbeat_period_s;
  status.process_id = wire.process_id;
  status.host = detail::string_or_empty(wire.host);
  return std::nullopt;
}

}  // namespace l2f::idl
