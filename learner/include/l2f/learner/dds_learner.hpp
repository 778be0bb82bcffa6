// The learner's DDS adapters: transitions in, policies and the run configuration out, heartbeats
// and metrics. LearnerService sees only the interfaces of l2f/learner/service.hpp.
#pragma once

#include <array>
#include <map>
#include <string>

#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/reporter.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/learner/service.hpp"

namespace l2f::learner {

class DdsTransitionSource final : public TransitionSource {
 public:
  // Its back-pressure bound is `steps_in_flight` steps in batches of `steps_per_batch` (the
  // run's service.transition_steps_in_flight and service.transitions_per_batch;
  // idl::transitions_qos).
  DdsTransitionSource(const dds::Participant& participant, std::uint32_t steps_per_batch,
                      std::uint32_t steps_in_flight);
  std::size_t take(std::vector<IncomingBatch>& out, std::size_t max_batches) override;
  void wait(std::chrono::milliseconds timeout) override;
  // Decoding refusals by reason, plus dds_sample_lost: samples Cyclone DDS reports as lost to
  // the reader. (SAMPLE_REJECTED is not a loss on this KEEP_ALL reliable topic: a sample refused
  // for the reader's resource limits is not acknowledged and comes again; that is back-pressure.)
  std::map<std::string, std::uint64_t> wire_rejections() const override;
  const dds::Reader& reader() const { return reader_; }
  // After the run: takes and discards whatever has arrived; returns whether no actor's writer is
  // matched any more (they stop on the learner's "finished" heartbeat, or are stopped by the
  // scripts). Cyclone DDS 0.10.2 can hang deleting a full KEEP_ALL reader that writers keep
  // sending to, so the reader is deleted only once this holds.
  bool drain();
  // IncomingBatch::writer of a sample whose writer has GUID `writer_guid`: the GUID hashed
  // (FNV-1a of its 16 bytes), never 0 ("unknown").
  static std::uint64_t identity_of_guid(const std::array<unsigned char, 16>& writer_guid);

 private:
  // The identity of the writer of a sample (IncomingBatch::writer): identity_of_guid.
  std::uint64_t writer_identity(dds_instance_handle_t publication);
  dds::Topic topic_;
  dds::Reader reader_;
  dds::ReadCondition ready_;
  dds::WaitSet waitset_;
  std::map<std::string, std::uint64_t> rejections_;
  RateLimitedLog log_;
  std::vector<IncomingBatch> spare_;
  dds::ReaderListener writers_;  // after reader_: destroyed before it
};

// The deployed policy on idl::kPolicyTopic, the behaviour policy on idl::kBehaviourPolicyTopic.
class DdsPolicyPublisher final : public PolicyPublisher {
 public:
  explicit DdsPolicyPublisher(const dds::Participant& participant);
  void publish(const policy::PolicySnapshot* deployed, const policy::PolicySnapshot& behaviour) override;
  // Waits until every matched reader of both topics acknowledged what was published; false on
  // timeout.
  bool flush(std::chrono::nanoseconds timeout) const;
  // Blocks until at least `count` readers of the deployed stream matched or the timeout passes;
  // returns whether they matched.
  bool wait_for_deployed_readers(std::uint32_t count, std::chrono::nanoseconds timeout) const;

 private:
  dds::Topic deployed_topic_, behaviour_topic_;
  dds::Writer deployed_writer_, behaviour_writer_;
  dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> sample_;
};

class DdsLearnerReporter final : public LearnerReporter {
 public:
  DdsLearnerReporter(const dds::Participant& participant, double heartbeat_period_s)
      : reporter_(participant, "learner", "0", heartbeat_period_s) {}
  // A change of state goes out at once (e.g. "diverged"), the same state once per period.
  void heartbeat(const std::string& state, std::uint64_t policy_version, std::uint64_t step) override {
    reporter_.heartbeat(state, policy_version, step, state != last_state_);
    last_state_ = state;
  }
  void metrics(std::uint64_t step, const std::vector<std::pair<std::string, double>>& values) override {
    reporter_.publish_metrics(step, values);
  }
  idl::ProcessReporter& process() { return reporter_; }

 private:
  idl::ProcessReporter reporter_;
  std::string last_state_;
};

// The end of a run: drains the transitions reader until no actor's writer is matched while the
// final policy is acknowledged (so no actor's last batches wait unacknowledged, on which its
// writer would linger when deleted); returns whether every writer left within `timeout`. Logs
// a warning when the final policy was not acknowledged by every reader.
bool drain_until_actors_left(DdsTransitionSource& source, const DdsPolicyPublisher& publisher,
                             std::chrono::milliseconds timeout);

// Publishes the run configuration once (latest value: late joiners get it); keep it alive for
// the learner's lifetime.
class RunConfigPublisher {
 public:
  RunConfigPublisher(const dds::Participant& participant, const std::string& run_id, const config::RunConfig& config);

 private:
  dds::Topic topic_;
  dds::Writer writer_;
};

}  // namespace l2f::learner
