// Raw CDR of topic l2f/run_config -> idl::from_wire (text-format config inside) -> the
// environment and the transition bounds actors and the learner derive from it.
#include "cdr_input.hpp"
#include "l2f/config.hpp"
#include "l2f/idl/run_config.hpp"
#include "l2f/idl/transitions.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  l2f::fuzz::with_cdr_sample<l2f_wire_RunConfiguration>(
      l2f_wire_RunConfiguration_desc, data, size, [](const l2f_wire_RunConfiguration& wire) {
        l2f::idl::RunConfiguration configuration;
        if (l2f::idl::from_wire(wire, configuration)) return;
        (void)l2f::environment_parameters<float>(configuration.run_config.environment());
        (void)l2f::idl::transition_bounds(configuration.run_config);
      });
  return 0;
}
