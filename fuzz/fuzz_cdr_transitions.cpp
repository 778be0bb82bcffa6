// Raw CDR of topic l2f/transitions -> idl::from_wire -> the learner's physical checks.
#include "cdr_input.hpp"
#include "l2f/idl/transitions.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const l2f::idl::TransitionBounds bounds = l2f::idl::transition_bounds(l2f::config::RunConfig{});
  l2f::fuzz::with_cdr_sample<l2f_wire_TransitionBatch>(
      l2f_wire_TransitionBatch_desc, data, size, [](const l2f_wire_TransitionBatch& wire) {
        l2f::idl::TransitionBatchHeader header;
        std::vector<l2f::learner::StepRecord> steps;
        if (!l2f::idl::from_wire(wire, header, steps)) (void)l2f::idl::check_steps(bounds, header, steps);
      });
  return 0;
}
