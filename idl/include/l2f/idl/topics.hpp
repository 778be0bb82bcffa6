// The l2f DDS topics: names, wire types and QoS in one place, so every process creates them
// alike (a writer and reader match only with the same name, type and compatible QoS). Names are
// stable: security permissions documents will name them (ROADMAP "Security").
#pragma once

#include <chrono>
#include <cstdint>

#include "l2f/dds/entity.hpp"
#include "l2f/dds/qos.hpp"
#include "metrics.h"
#include "policy.h"
#include "run_config.h"
#include "status.h"
#include "transitions.h"

namespace l2f::idl {

// actor -> learner, back-pressure stream (idl/transitions.idl).
inline constexpr const char* kTransitionsTopic = "l2f/transitions";
// learner -> evaluator, flight stacks; ROS 2 topic /l2f/policy (idl/policy.idl): the deployed
// policy, TD3's Polyak-averaged actor target.
inline constexpr const char* kPolicyTopic = "rt/l2f/policy";
// learner -> actors, the same type: the behaviour policy, TD3's online actor, which the actors
// explore with (idl/policy.idl). Not for flight stacks.
inline constexpr const char* kBehaviourPolicyTopic = "l2f/behaviour_policy";
// every process -> monitors (idl/metrics.idl).
inline constexpr const char* kMetricsTopic = "l2f/metrics";
// learner -> actors, evaluator, latest value (idl/run_config.idl).
inline constexpr const char* kRunConfigTopic = "l2f/run_config";
// every process -> monitors, heartbeats (idl/status.idl).
inline constexpr const char* kStatusTopic = "l2f/status";

// The transitions stream holds service.transition_steps_in_flight steps in flight before a writer
// blocks (back-pressure): the reader's and each writer's resource limit, counted in batches of
// service.transitions_per_batch steps. It bounds how far an actor's data runs ahead of the
// learner's ingest, so how old a policy made the newest data (common/proto/config.proto).
// The most batches in flight and the fewest (one being written while one is read).
inline constexpr std::int32_t kTransitionBatchesInFlight = 256;
inline constexpr std::int32_t kMinTransitionBatchesInFlight = 2;
// steps_in_flight / steps_per_batch rounded up, within those two bounds (0 counts as 1).
std::int32_t transition_batches_in_flight(std::uint32_t steps_per_batch, std::uint32_t steps_in_flight);
// Metrics and status samples kept per writer for late acknowledgments.
inline constexpr std::int32_t kEventsDepth = 32;

// Back-pressure stream for batches of `steps_per_batch` steps, `steps_in_flight` of them in
// flight; writers and the reader of a run use its service.transitions_per_batch and
// service.transition_steps_in_flight.
dds::Qos transitions_qos(std::uint32_t steps_per_batch, std::uint32_t steps_in_flight);
// The same with the most batches in flight, for tools and tests that follow no run's batch size.
dds::Qos transitions_qos();
dds::Qos policy_qos();       // latest value, data representation XCDR1 (ROS 2); both policy topics
dds::Qos metrics_qos();      // events, reliable
dds::Qos run_config_qos();   // latest value
// Events, reliable, with automatic liveliness: a reader notices a dead process after
// `liveliness_lease` (l2f-monitor also counts missed heartbeats).
dds::Qos status_qos(std::chrono::nanoseconds liveliness_lease = std::chrono::seconds(3));

// Each topic with its name, type and QoS.
dds::Topic transitions_topic(const dds::Participant& participant);
// Which of the learner's two policies a policy topic carries (the same snapshot type).
enum class PolicyStream {
  kDeployed,   // kPolicyTopic: what consumers fly and evaluate
  kBehaviour,  // kBehaviourPolicyTopic: what the actors act with
};
dds::Topic policy_topic(const dds::Participant& participant, PolicyStream stream = PolicyStream::kDeployed);
dds::Topic metrics_topic(const dds::Participant& participant);
dds::Topic run_config_topic(const dds::Participant& participant);
dds::Topic status_topic(const dds::Participant& participant);

}  // namespace l2f::idl
