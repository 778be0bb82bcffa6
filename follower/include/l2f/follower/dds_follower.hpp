// The follower's transport: the policy topic (rt/l2f/policy, idl/policy.idl) read with the
// policy QoS (RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1: a follower that starts late gets the
// current policy at once), each sample converted to the plain PolicyDescription without Protobuf
// and offered to the Follower; and the follower's heartbeat and metrics on the status and
// metrics topics (role "follower"), so that l2f-monitor lists it beside the other processes.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <string>

#include "l2f/dds/entity.hpp"
#include "l2f/follower/follower.hpp"
#include "l2f/idl/reporter.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/log.hpp"

namespace l2f::follower {

// The sample as a PolicyDescription; a Rejection with reason "malformed" when its sequences do
// not make layers (lengths without buffers, layer sequences of different lengths, weights or
// biases that do not add up to the layers).
std::optional<Rejection> from_wire(const l2f_msg_dds__PolicySnapshot_& wire, PolicyDescription& out);

class DdsPolicyFollower {
 public:
  DdsPolicyFollower(const dds::Participant& participant, Follower& follower, const std::string& id);

  // Takes every sample that arrived and offers it; returns how many were swapped in. A rejected
  // sample is counted by reason and logged (at a bounded rate).
  std::size_t poll();
  // Blocks until a sample may have arrived or the timeout passes.
  void wait(std::chrono::milliseconds timeout) const { waitset_.wait(timeout); }
  // Heartbeat (state "waiting_for_policy" or "flying run <id>", the version flying) and, every
  // `metrics_period`, the metrics: policy_version, policies_accepted, policies_rejected and
  // rejected_<reason> per reason.
  void report(bool force = false);
  // Rejections by reason: the follower's gates and the wire conversion's.
  std::map<std::string, std::uint64_t> rejections() const;
  std::uint64_t rejected() const;
  const dds::Reader& reader() const { return reader_; }

 private:
  Follower& follower_;
  dds::Topic topic_;
  dds::Reader reader_;
  dds::ReadCondition ready_;
  dds::WaitSet waitset_;
  idl::ProcessReporter reporter_;
  RateLimitedLog log_;
  std::map<std::string, std::uint64_t> wire_rejections_;
  std::chrono::steady_clock::time_point last_metrics_{};
  std::chrono::milliseconds metrics_period_{1000};
};

// l2f-policy-follower (follower/apps): the live policy (or a saved one) flying the simulator.
struct PolicyFollowerOptions {
  std::uint32_t domain_id = 0;
  std::string id = "0";
  std::string pinned_run;
  std::optional<std::uint64_t> pinned_version;
  // Seconds of simulated flight at the control rate (0: until stopped).
  double duration_s = 0;
  // Fly this policy.pb instead of the topic (no DDS at all then).
  std::string policy_file;
  // Pace the loop at the wall clock (500 Hz real time); off runs as fast as it can.
  bool real_time = true;
  double print_interval_s = 1.0;
};

// Flies the paper's airframe (l2f::step, dt 2 ms) with the follower at 500 Hz from a hover at
// the origin, the policy arriving on another thread; prints the position error and the policy
// version once per print interval, and restarts from the origin after a crash. Returns the exit
// status (1 when no policy ever flew).
int run_policy_follower(const PolicyFollowerOptions& options, const std::atomic<bool>& stop);

}  // namespace l2f::follower
