// Raw CDR of topic l2f/metrics -> idl::from_wire.
#include "cdr_input.hpp"
#include "l2f/idl/metrics.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  l2f::fuzz::with_cdr_sample<l2f_wire_Metrics>(l2f_wire_Metrics_desc, data, size, [](const l2f_wire_Metrics& wire) {
    l2f::idl::Metrics metrics;
    (void)l2f::idl::from_wire(wire, metrics);
  });
  return 0;
}
