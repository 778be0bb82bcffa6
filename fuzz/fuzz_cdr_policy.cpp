// Raw CDR of topic rt/l2f/policy -> idl::from_wire -> verification -> the policy filter.
#include "cdr_input.hpp"
#include "l2f/actor/policy_filter.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/policy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  l2f::fuzz::with_cdr_sample<l2f_msg_dds__PolicySnapshot_>(
      l2f_msg_dds__PolicySnapshot__desc, data, size, [](const l2f_msg_dds__PolicySnapshot_& wire) {
        l2f::policy::PolicySnapshot snapshot;
        if (l2f::idl::from_wire(wire, snapshot)) return;
        try {
          l2f::policy::PolicyRunner runner(snapshot);
          l2f::actor::PolicyFilter filter;
          filter.pin_run(snapshot.run_id());
          (void)filter.admit(snapshot, "");
        } catch (const l2f::policy::SnapshotError&) {
        }
      });
  return 0;
}
