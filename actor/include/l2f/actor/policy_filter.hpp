// Which policy snapshots a follower of a run (an actor, the live evaluator) takes, before DDS
// Security authenticates writers. Pure: the DDS policy source feeds it what each sample claims
// and which DDS participant wrote it.
//
// A follower pins the run id it joined and the DDS participant that published that run's
// configuration (the learner). Then a snapshot is taken only
//   - of the pinned run                                          (else "foreign_run"),
//   - from the learner's participant, once it is known           (else "not_from_learner"),
//   - above the last version taken from that participant         (else "stale_version"),
//   - at a training step not below the last one taken from it    (else "training_step_backwards").
// Versions and steps are compared per participant: a stranger's snapshot, whatever version it
// claims, can neither displace the learner's policies nor lock them out. A learner that was
// restarted publishes a new run configuration from its new participant; the follower moves to
// it (set_learner), and the newest snapshot the new learner sent before that is taken then.
// While no learner is known (no run configuration seen, or a writer whose participant cannot be
// looked up) versions and steps must rise across all writers, as before; reset() is the
// operator's way out of a lock-out in that mode.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "l2f/rejection.hpp"
#include "policy.pb.h"

namespace l2f::actor {

class PolicyFilter {
 public:
  void pin_run(const std::string& run_id) { run_id_ = run_id; }
  const std::string& run_id() const { return run_id_; }
  // The participant (GUID text, l2f::dds::Reader::writer_participant) of the run's learner.
  // Returns the newest snapshot that participant sent before it was known to be the learner,
  // if it is acceptable now (the caller takes it as if just received).
  std::optional<policy::PolicySnapshot> set_learner(const std::string& participant);
  const std::string& learner() const { return learner_; }

  // Empty when `snapshot` (already verified: checksum, sizes, test vector) may be used; it is
  // then the current one. `participant` is empty when unknown.
  RejectionOr admit(const policy::PolicySnapshot& snapshot, const std::string& participant);
  // Forgets every version and step seen (an operator's reset); the pins stay.
  void reset();

  std::uint64_t current_version() const { return current_version_; }

 private:
  struct Last {
    std::uint64_t version = 0, training_step = 0;
    bool any = false;
  };
  RejectionOr check_rising(const Last& last, const policy::PolicySnapshot& snapshot) const;
  std::string run_id_;
  std::string learner_;
  // Per participant (bounded: strangers' entries are not kept).
  std::map<std::string, Last> last_;
  Last global_;
  std::uint64_t current_version_ = 0;
  // The newest snapshot refused only because its participant was not (yet) the learner.
  std::optional<policy::PolicySnapshot> pending_;
  std::string pending_participant_;
};

}  // namespace l2f::actor
