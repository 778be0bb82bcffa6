#include "l2f/idl/metrics.hpp"

#include <cmath>
#include <cstring>

#include "l2f/dds/sample.hpp"
#include "wire_checks.hpp"

namespace l2f::idl {

using detail::reject;

void to_wire(const Metrics& metrics, l2f_wire_Metrics& wire) {
  dds::assign_string(wire.source_role, metrics.source_role);
  dds::assign_string(wire.source_id, metrics.source_id);
  wire.time_s = metrics.time_s;
  wire.training_step = metrics.training_step;
  auto* values = dds::resize_sequence(wire.values, static_cast<std::uint32_t>(metrics.values.size()));
  for (std::size_t i = 0; i < metrics.values.size(); ++i) {
    dds::assign_string(values[i].name, metrics.values[i].first);
    values[i].value = metrics.values[i].second;
  }
}

RejectionOr from_wire(const l2f_wire_Metrics& wire, Metrics& metrics) {
  if (wire.values._length > kMaxMetricValues)
    return reject("too_many_values",
                  std::to_string(wire.values._length) + " values, at most " + std::to_string(kMaxMetricValues));
  if (detail::malformed(wire.values)) return reject("malformed_sequence", "values has a length but no buffer");
  if (wire.source_role == nullptr || *wire.source_role == '\0') return reject("empty_role", "source_role is empty");
  if (!std::isfinite(wire.time_s)) return reject("non_finite", "time_s = " + std::to_string(wire.time_s));
  for (std::uint32_t i = 0; i < wire.values._length; ++i) {
    const char* name = wire.values._buffer[i].name;
    const std::size_t length = name == nullptr ? 0 : std::strlen(name);
    if (length == 0 || length > kMaxMetricNameLength)
      return reject("bad_name", "values[" + std::to_string(i) + "].name has " + std::to_string(length) + " characters");
  }
  metrics.source_role = wire.source_role;
  metrics.source_id = detail::string_or_empty(wire.source_id);
  metrics.time_s = wire.time_s;
  metrics.training_step = wire.training_step;
  metrics.values.resize(wire.values._length);
  for (std::uint32_t i = 0; i < wire.values._length; ++i)
    metrics.values[i] = {wire.values._buffer[i].name, wire.values._buffer[i].value};
  return std::nullopt;
}

}  // namespace l2f::idl
