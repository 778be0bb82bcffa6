// Transition batches (topic l2f/transitions, idl/transitions.idl) <-> replay-buffer records. The
// batch header, the bounds and the physical checks are pure (l2f/transition_batch.hpp).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "config.pb.h"
#include "l2f/idl/rejection.hpp"
#include "l2f/step_record.hpp"
#include "l2f/transition_batch.hpp"
#include "transitions.h"

namespace l2f::idl {

using l2f::kMaxStepsPerBatch;
using l2f::TransitionBatchHeader;
using l2f::TransitionBounds;
using l2f::check_steps;
using l2f::transition_bounds;

// Fills `wire` with the header and the steps, reusing its buffers (keep one
// dds::OwnedSample<l2f_wire_TransitionBatch> per writer). A step carries its next observations
// only when it is final (terminated or truncated); for every other step they are not sent and
// come back as zeros. Throws std::invalid_argument for more than kMaxStepsPerBatch steps.
void to_wire(const TransitionBatchHeader& header, std::span<const learner::StepRecord> steps,
             l2f_wire_TransitionBatch& wire);

// Decodes a received batch into `header` and `steps` (resized, capacity reused). Rejections:
//   too_many_steps             more than kMaxStepsPerBatch steps
//   malformed_sequence         a sequence with a length but no buffer
//   actor_id_mismatch          a step's actor_id differs from the batch's
//   non_finite                 NaN or infinity in any float of a step
//   final_observation_size     a final step without its next observations, or a non-final step
//                              with them (length must be 1 exactly when terminated or truncated)
// On a rejection `header` and `steps` hold unspecified values.
RejectionOr from_wire(const l2f_wire_TransitionBatch& wire, TransitionBatchHeader& header,
                      std::vector<learner::StepRecord>& steps);

}  // namespace l2f::idl
