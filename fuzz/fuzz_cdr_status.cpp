// Raw CDR of topic l2f/status -> idl::from_wire.
#include "cdr_input.hpp"
#include "l2f/idl/status.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  l2f::fuzz::with_cdr_sample<l2f_wire_Status>(l2f_wire_Status_desc, data, size, [](const l2f_wire_Status& wire) {
    l2f::idl::Status status;
    (void)l2f::idl::from_wire(wire, status);
  });
  return 0;
}
