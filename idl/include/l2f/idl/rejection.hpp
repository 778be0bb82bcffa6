// Why a received sample was refused. Converters from wire samples never throw and never crash
// on malformed input: they return a Rejection, which the process counts by `reason`.
#pragma once

#include <optional>
#include <string>

namespace l2f::idl {

struct Rejection {
  // Short stable key for counting and metrics names, e.g. "non_finite", "weights_size".
  std::string reason;
  // Where and what, e.g. "steps[3].critic_observation[7] = nan".
  std::string detail;
};

// Empty when the sample was accepted.
using RejectionOr = std::optional<Rejection>;

}  // namespace l2f::idl
