// Policy snapshots (topic rt/l2f/policy, idl/policy.idl) <-> common/proto/policy.proto.
#pragma once

#include <cstdint>

#include "l2f/idl/rejection.hpp"
#include "policy.h"
#include "policy.pb.h"

namespace l2f::idl {

// The wire format this code writes and the only one it reads.
inline constexpr std::uint32_t kPolicyFormatVersion = 1;

// Fills `wire` from `snapshot`, layers flattened into parallel sequences and one weights and one
// biases sequence in layer order (buffers reused). Unset proto fields are sent as their
// defaults. Throws std::invalid_argument when a layer's weights are not input_size x
// output_size values or its biases not output_size values (the flattening would lose them).
void to_wire(const policy::PolicySnapshot& snapshot, l2f_msg_dds__PolicySnapshot_& wire);

// Rebuilds the snapshot (every field set) from a received sample. Lossless: from_wire(to_wire(s))
// equals s for a snapshot with every field set. Rejections:
//   unsupported_format_version  format_version is not kPolicyFormatVersion
//   malformed_sequence          a sequence with a length but no buffer
//   layer_count_mismatch        layer input, output and activation sequences differ in length
//   unknown_activation          an activation outside l2f.policy.LayerActivation
//   layer_size                  a layer of size 0
//   layer_chain                 layer l's input size differs from layer l-1's output size
//   weights_size, biases_size   the concatenated sequences do not hold the layers' values
//   test_vector_size            test_observation / test_action neither empty nor of the first
//                               layer's input / last layer's output size
//   non_finite                  NaN or infinity in weights, biases or the test vector
RejectionOr from_wire(const l2f_msg_dds__PolicySnapshot_& wire, policy::PolicySnapshot& snapshot);

}  // namespace l2f::idl
