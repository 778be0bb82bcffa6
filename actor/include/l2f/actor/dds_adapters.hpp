// The actor's transport: a DDS adder for the transitions topic, a DDS variable source for the
// policy topic, and the run configuration the learner publishes. Everything above these
// adapters (QuadrotorActor) sees only the Adder / VariableSource interfaces.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "l2f/actor/actor.hpp"
#include "l2f/actor/policy_filter.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/run_config.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/log.hpp"
#include "l2f/policy.hpp"

namespace l2f::actor {

// Publishes an actor's steps in batches of `steps_per_batch` with rising sequence numbers. A
// batch holds steps of one policy version. The topic is RELIABLE + KEEP_ALL with bounded
// resources (`steps_in_flight` steps, the run's service.transition_steps_in_flight): when the
// learner is behind, writing blocks (back-pressure) and is retried until it succeeds or `stop`
// turns true; with no learner matched it waits for one, since a volatile topic would drop what
// is written to nobody.
class DdsTransitionAdder final : public Adder {
 public:
  DdsTransitionAdder(const dds::Participant& participant, std::uint32_t actor_id, std::uint32_t steps_per_batch,
                     std::uint32_t steps_in_flight, const std::atomic<bool>& stop);
  void set_run(const std::string& run_id, std::uint64_t environment_hash);
  // Called about every 200 ms while a write waits for a learner or for back-pressure to ease
  // (heartbeats keep the process visible as alive but blocked).
  void on_blocked(std::function<void()> tick) { on_blocked_ = std::move(tick); }
  // Flushes what was acted with the previous version before the new one's steps start.
  void set_policy_version(std::uint64_t version);
  void add(const learner::StepRecord& step) override;
  void flush() override;
  // At the end of the actor: flushes, then waits up to `timeout` until the learner acknowledged
  // every batch (a batch written just before the process exits is otherwise lost whenever the
  // learner had not yet matched this writer, e.g. right after a cut link); returns whether it did.
  bool finish(std::chrono::milliseconds timeout);

  std::uint64_t batches_sent() const { return sequence_; }
  std::uint64_t steps_sent() const { return steps_sent_; }
  // Steps of batches that could not be written when the actor stopped (no learner, or one that
  // took nothing for kStopWriteTimeout).
  std::uint64_t unsent_steps() const { return unsent_steps_; }
  // Time spent blocked by back-pressure or waiting for a learner [s].
  double blocked_s() const { return blocked_s_; }
  const dds::Writer& writer() const { return writer_; }

 private:
  std::uint32_t actor_id_;
  std::uint32_t steps_per_batch_;
  const std::atomic<bool>& stop_;
  idl::TransitionBatchHeader header_;
  std::vector<learner::StepRecord> pending_;
  std::uint64_t sequence_ = 0;
  std::uint64_t unsent_steps_ = 0;
  std::uint64_t steps_sent_ = 0;
  double blocked_s_ = 0;
  std::function<void()> on_blocked_;
  dds::Topic topic_;
  dds::Writer writer_;
  dds::OwnedSample<l2f_wire_TransitionBatch> sample_;
};

// Receives policy snapshots and hands out the newest verified one. A snapshot is accepted only
// if it converts from the wire, fits the expected observation size, passes
// policy::verify_snapshot (checksum, sizes, test vector) and passes the PolicyFilter (run id,
// the learner's participant, versions and training steps rising per participant); anything
// else is rejected, counted by reason and logged at a bounded rate. It also follows the run
// configuration topic: a learner restarted for the pinned run (a new participant) becomes the
// one whose policies are taken.
class DdsPolicySource final : public VariableSource {
 public:
  // `stream`: the actors read the behaviour policy, the live evaluator the deployed one.
  DdsPolicySource(const dds::Participant& participant, int observation_size, idl::PolicyStream stream);
  // The run joined: its id and the participant that published its configuration.
  void follow_run(const idl::RunConfiguration& run);
  void set_run_id(const std::string& run_id) { filter_.pin_run(run_id); }
  std::shared_ptr<const VersionedPolicy> latest() override;
  // The snapshot of latest() (null before the first one).
  std::shared_ptr<const policy::PolicySnapshot> latest_snapshot() {
    poll();
    return current_snapshot_;
  }
  // Waits for the first acceptable policy; nullptr when `stop` turned true first.
  std::shared_ptr<const VersionedPolicy> wait_for_policy(const std::atomic<bool>& stop,
                                                         const std::function<void()>& tick = {});
  // Blocks until a sample may have arrived or the timeout passes.
  void wait(std::chrono::milliseconds timeout) const { waitset_.wait(timeout); }
  // Rejected samples by reason (idl::from_wire's, "observation_size", "verification", and
  // PolicyFilter's), and their sum.
  const std::map<std::string, std::uint64_t>& rejections() const { return rejections_; }
  std::uint64_t rejected() const;
  std::uint64_t accepted() const { return accepted_; }
  // Receive time of the newest accepted policy (for latency measurements).
  std::chrono::steady_clock::time_point accepted_at() const { return accepted_at_; }

 private:
  void poll();
  // `runner` is the snapshot's, verified; null: verified here.
  void install(policy::PolicySnapshot snapshot, std::shared_ptr<policy::PolicyRunner> runner = nullptr);
  void reject(const std::string& reason, const std::string& detail);
  int observation_size_;
  PolicyFilter filter_;
  std::string run_id_;
  std::uint64_t environment_hash_ = 0;
  dds::Topic topic_;
  dds::Reader reader_;
  dds::Topic run_config_topic_;
  dds::Reader run_config_reader_;
  dds::ReadCondition ready_;
  dds::WaitSet waitset_;
  // poll() runs every actor step; it takes only what may have arrived. A sample's writer is
  // known by the GUID recorded when it matched (also when the learner left before the take).
  dds::ReaderListener policy_listener_;
  dds::ReaderListener run_config_listener_;
  std::shared_ptr<const VersionedPolicy> current_;
  std::shared_ptr<const policy::PolicySnapshot> current_snapshot_;
  std::map<std::string, std::uint64_t> rejections_;
  RateLimitedLog log_;
  std::uint64_t accepted_ = 0;
  std::chrono::steady_clock::time_point accepted_at_{};
};

// Watches the status topic for the end of the run: a learner heartbeat in state "finished"
// means the step target is reached and the final policy and checkpoint are written, so further
// transitions would only be dropped as surplus. Actors stop then, which also lets the learner
// leave DDS cleanly (it waits for the transition writers to go).
class LearnerWatch {
 public:
  explicit LearnerWatch(const dds::Participant& participant);
  // Takes what arrived since the last call (cheap when nothing did); true once a learner
  // reported "finished".
  bool learner_finished();

 private:
  dds::Topic topic_;
  dds::Reader reader_;
  bool finished_ = false;
};

// A VersionedPolicy that runs a verified snapshot (throws policy::SnapshotError otherwise).
std::shared_ptr<const VersionedPolicy> make_versioned_policy(const policy::PolicySnapshot& snapshot);
// The same around a runner already built (and so verified) from its snapshot.
std::shared_ptr<const VersionedPolicy> make_versioned_policy(std::shared_ptr<policy::PolicyRunner> runner);

// Waits for the learner's run configuration (latest-value topic); nullopt when `stop` turned
// true first. Rejected samples are logged and skipped.
// `tick` runs about every 200 ms while waiting (heartbeats).
std::optional<idl::RunConfiguration> wait_for_run_configuration(const dds::Participant& participant,
                                                                const std::atomic<bool>& stop,
                                                                const std::function<void()>& tick = {});

}  // namespace l2f::actor
