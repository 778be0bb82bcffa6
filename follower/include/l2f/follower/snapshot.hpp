// policy.pb (common/proto/policy.proto) to the follower's plain PolicyDescription: for programs
// that fly a saved snapshot and for the tests. Not part of l2f::follower_core (it needs
// Protobuf); a flight stack receives the policy over DDS (l2f/follower/dds_follower.hpp) or a
// generated header instead.
#pragma once

#include <stdexcept>
#include <string>

#include "l2f/follower/policy.hpp"
#include "policy.pb.h"

namespace l2f::follower {

// Every field as the snapshot has it (nothing checked: the follower's gates decide).
PolicyDescription from_snapshot(const policy::PolicySnapshot& snapshot);
// Reads and parses a policy.pb; a missing or unparsable file throws std::runtime_error naming it.
PolicyDescription load_policy_file(const std::string& path);

}  // namespace l2f::follower
