// A policy writer on a policy topic (the deployed one unless told) of one DDS participant (the
// learner's QoS: reliable, transient-local, keep-last 1), for tests of the policy followers:
// writes a snapshot as the learner would, or a wire sample corrupted after conversion, as an
// outsider could.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>

#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/policy.hpp"

namespace l2f::test {

class DdsPolicyWriter {
 public:
  explicit DdsPolicyWriter(const dds::Participant& participant,
                           idl::PolicyStream stream = idl::PolicyStream::kDeployed)
      : topic_(idl::policy_topic(participant, stream)),
        writer_(participant, topic_, idl::policy_qos()),
        sample_(l2f_msg_dds__PolicySnapshot__desc) {}
  void publish(const policy::PolicySnapshot& snapshot,
               const std::function<void(l2f_msg_dds__PolicySnapshot_&)>& corrupt = {}) {
    if (!corrupt) {
      idl::to_wire(snapshot, *sample_);
      writer_.write(sample_.get());
      return;
    }
    // A sample of its own: the corruption may leave lengths that a later to_wire must not reuse.
    dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> corrupted(l2f_msg_dds__PolicySnapshot__desc);
    idl::to_wire(snapshot, *corrupted);
    corrupt(*corrupted);
    writer_.write(corrupted.get());
  }
  bool wait_for_readers(std::uint32_t readers, std::chrono::milliseconds timeout) {
    return writer_.wait_for_readers(readers, timeout);
  }

 private:
  dds::Topic topic_;
  dds::Writer writer_;
  dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> sample_;
};

}  // namespace l2f::test
