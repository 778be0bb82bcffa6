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
// learner -> actors, evaluator, flight stacks; ROS 2 topic /l2f/policy (idl/policy.idl).
inline constexpr const char* kPolicyTopic = "rt/l2f/policy";
// every process -> monitors (idl/metrics.idl).
inline constexpr const char* kMetricsTopic = "l2f/metrics";
// learner -> actors, evaluator, latest value (idl/run_config.idl).
inline constexpr const char* kRunConfigTopic = "l2f/run_config";
// every process -> monitors, heartbeats (idl/status.idl).
inline constexpr const char* kStatusTopic = "l2f/status";

// Batches the transitions reader may hold before the writer blocks (back-pressure); with 64-step
// batches that is 16384 steps in flight.
inline constexpr std::int32_t kTransitionBatchesInFlight = 256;
// Metrics and status samples kept per writer for late acknowledgments.
inline constexpr std::int32_t kEventsDepth = 32;

dds::Qos transitions_qos();  // back-pressure stream
dds::Qos policy_qos();       // latest value, data representation XCDR1 (ROS 2)
dds::Qos metrics_qos();      // events, reliable
dds::Qos run_config_qos();   // latest value
// Events, reliable, with automatic liveliness: a reader notices a dead process after
// `liveliness_lease` (l2f-monitor also counts missed heartbeats).
dds::Qos status_qos(std::chrono::nanoseconds liveliness_lease = std::chrono::seconds(3));

// Each topic with its name, type and QoS.
dds::Topic transitions_topic(const dds::Participant& participant);
dds::Topic policy_topic(const dds::Participant& participant);
dds::Topic metrics_topic(const dds::Participant& participant);
dds::Topic run_config_topic(const dds::Participant& participant);
dds::Topic status_topic(const dds::Participant& participant);

}  // namespace l2f::idl
