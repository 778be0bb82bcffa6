// Transition batches (topic l2f/transitions, idl/transitions.idl) <-> replay-buffer records.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "l2f/idl/rejection.hpp"
#include "l2f/step_record.hpp"
#include "transitions.h"

namespace l2f::idl {

// What a batch says about its steps as a whole.
struct TransitionBatchHeader {
  std::string run_id;
  std::uint32_t actor_id = 0;
  std::uint64_t batch_sequence_number = 0;  // 0, 1, 2, ... per actor
  std::uint64_t policy_version = 0;         // policy that chose the actions
  std::uint64_t environment_hash = 0;       // l2f::config::environment_hash
  // Start time of the actor process [ns since the Unix epoch]; sequence numbers count within
  // one incarnation, so a restarted actor with the same id starts a new stream.
  std::uint64_t actor_incarnation = 0;
};

// Largest batch a receiver accepts (an actor sends 64 steps per batch by default).
inline constexpr std::uint32_t kMaxStepsPerBatch = 16384;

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
