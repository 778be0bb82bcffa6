// A policy snapshot (common/proto/policy.proto) as a BatchPolicy for the benchmarks. Minimal:
// structural checks and the embedded test vector; common's policy library does the full
// verification (checksum) where available.
#pragma once

#include <stdexcept>
#include <string>

#include "l2f/evaluation.hpp"
#include "l2f/nn/mlp.hpp"
#include "policy.pb.h"

namespace l2f::evaluator {

// A snapshot that cannot be flown; the message says which field is wrong.
class SnapshotError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads a binary policy.pb; throws SnapshotError when the file is missing or does not parse.
policy::PolicySnapshot read_policy_snapshot(const std::string& path);

// The actor network of the snapshot (weights row-major [out x in] in the file). Throws
// SnapshotError on an empty network, sizes that do not chain, weight or bias counts that do
// not match, an unknown activation, non-finite weights, an input size other than
// observation_size, an output size other than 4, or a test observation whose computed action
// differs from the stored test action by more than 1e-4.
nn::Mlp<float> snapshot_network(const policy::PolicySnapshot& snapshot);

// The snapshot's deterministic actor as a BatchPolicy (it holds its own copy of the network).
BatchPolicy snapshot_policy(const policy::PolicySnapshot& snapshot);

}  // namespace l2f::evaluator
