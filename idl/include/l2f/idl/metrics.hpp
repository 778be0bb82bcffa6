// Metrics (topic l2f/metrics, idl/metrics.idl) <-> a plain record.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "l2f/idl/rejection.hpp"
#include "metrics.h"

namespace l2f::idl {

struct Metrics {
  std::string source_role;  // "learner", "actor", "evaluator", ...
  std::string source_id;
  double time_s = 0;        // [s since the Unix epoch]
  std::uint64_t training_step = 0;
  // Name (unit as suffix) and value; a value may be NaN for "not available" (e.g. no survivor).
  std::vector<std::pair<std::string, double>> values;
};

inline constexpr std::uint32_t kMaxMetricValues = 1024;
inline constexpr std::size_t kMaxMetricNameLength = 128;

void to_wire(const Metrics& metrics, l2f_wire_Metrics& wire);
// Rejections: too_many_values, malformed_sequence, empty_role, bad_name (empty or longer than
// kMaxMetricNameLength), non_finite (time_s).
RejectionOr from_wire(const l2f_wire_Metrics& wire, Metrics& metrics);

}  // namespace l2f::idl
