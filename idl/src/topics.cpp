#include "l2f/idl/topics.hpp"

#include <algorithm>

namespace l2f::idl {

std::int32_t transition_batches_in_flight(std::uint32_t steps_per_batch, std::uint32_t steps_in_flight) {
  const std::uint64_t per_batch = std::max<std::uint32_t>(steps_per_batch, 1);
  const std::uint64_t batches = (std::uint64_t{steps_in_flight} + per_batch - 1) / per_batch;
  return static_cast<std::int32_t>(
      std::clamp<std::uint64_t>(batches, kMinTransitionBatchesInFlight, kTransitionBatchesInFlight));
}

namespace {
// A blocked write returns within 200 ms so a blocked actor keeps heartbeating between retries.
dds::Qos transitions_back_pressure(std::int32_t batches_in_flight) {
  return dds::back_pressure_stream_qos(batches_in_flight, std::chrono::milliseconds(200));
}
}  // namespace

dds::Qos transitions_qos(std::uint32_t steps_per_batch, std::uint32_t steps_in_flight) {
  return transitions_back_pressure(transition_batches_in_flight(steps_per_batch, steps_in_flight));
}
dds::Qos transitions_qos() { return transitions_back_pressure(kTransitionBatchesInFlight); }
// XCDR1 so that ROS 2 subscribers (rmw_cyclonedds_cpp) match the policy topic (idl/WIRE.md).
dds::Qos policy_qos() { return dds::latest_value_qos().xcdr1_data_representation(); }
dds::Qos metrics_qos() { return dds::events_qos(kEventsDepth, dds::Delivery::kReliable); }
dds::Qos run_config_qos() { return dds::latest_value_qos(); }
dds::Qos status_qos(std::chrono::nanoseconds liveliness_lease) {
  auto qos = dds::events_qos(kEventsDepth, dds::Delivery::kReliable);
  qos.liveliness_automatic(liveliness_lease);
  return qos;
}

dds::Topic transitions_topic(const dds::Participant& participant) {
  return dds::Topic(participant, l2f_wire_TransitionBatch_desc, kTransitionsTopic, transitions_qos());
}
dds::Topic policy_topic(const dds::Participant& participant, PolicyStream stream) {
  const char* name = stream == PolicyStream::kBehaviour ? kBehaviourPolicyTopic : kPolicyTopic;
  return dds::Topic(participant, l2f_msg_dds__PolicySnapshot__desc, name, policy_qos());
}
dds::Topic metrics_topic(const dds::Participant& participant) {
  return dds::Topic(participant, l2f_wire_Metrics_desc, kMetricsTopic, metrics_qos());
}
dds::Topic run_config_topic(const dds::Participant& participant) {
  return dds::Topic(participant, l2f_wire_RunConfiguration_desc, kRunConfigTopic, run_config_qos());
}
dds::Topic status_topic(const dds::Participant& participant) {
  return dds::Topic(participant, l2f_wire_Status_desc, kStatusTopic, status_qos());
}

}  // namespace l2f::idl
