// The distributed learner (l2f-learner): ingests transition batches from any number of actors
// into the replay buffer, keeps the paper's update ratio with a sample-to-insert limiter,
// publishes policy snapshots, metrics and checkpoints. Transport sits behind the small
// interfaces below (DDS adapters in learner/src/dds_learner.cpp; tests use fakes).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "checkpoint.pb.h"
#include "config.pb.h"
#include "l2f/environment.hpp"
#include "l2f/transition_batch.hpp"
#include "l2f/learner/rate_limiter.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/diagnostics.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/log.hpp"
#include "policy.pb.h"

namespace l2f::learner {

struct IncomingBatch {
  TransitionBatchHeader header;
  std::vector<StepRecord> steps;
  // The DDS writer the batch came from (a hash of its GUID, stable across rediscovery); 0 unknown.
  std::uint64_t writer = 0;
  // When that writer wrote it: the sample's DDS source timestamp [ns since the Unix epoch];
  // 0 when unknown.
  std::uint64_t written_ns = 0;
};

class TransitionSource {
 public:
  virtual ~TransitionSource() = default;
  // Moves up to `max_batches` decoded batches into `out` (cleared first); returns how many.
  virtual std::size_t take(std::vector<IncomingBatch>& out, std::size_t max_batches) = 0;
  // Blocks until data may be there or the timeout passes.
  virtual void wait(std::chrono::milliseconds timeout) = 0;
  // Samples that could not be decoded, by reason.
  virtual std::map<std::string, std::uint64_t> wire_rejections() const { return {}; }
};

// The learner's two policies of one version: `deployed` (the Polyak-averaged actor target) is
// what consumers fly and evaluate, `behaviour` (the online actor) is what the actors act with.
class PolicyPublisher {
 public:
  virtual ~PolicyPublisher() = default;
  // One publication: the actors' behaviour policy, and the deployed one (evaluator, flight
  // stacks) when `deployed` is not null (service.deployed_policy_publish_interval_actor_updates).
  virtual void publish(const policy::PolicySnapshot* deployed, const policy::PolicySnapshot& behaviour) = 0;
};

class LearnerReporter {
 public:
  virtual ~LearnerReporter() = default;
  virtual void heartbeat(const std::string& state, std::uint64_t policy_version, std::uint64_t step) = 0;
  virtual void metrics(std::uint64_t step, const std::vector<std::pair<std::string, double>>& values) = 0;
};

// Accepts the batches of this run, in order per actor stream: a foreign run id, another
// environment (hash), a batch older than one already taken ("out_of_order") or from an
// incarnation of the actor older than the newest one seen ("stale_incarnation") is rejected and
// counted; a batch past the expected one is taken and the missing ones are counted as sequence
// gaps. A newer incarnation (the actor process was restarted) starts a new stream at 0.
//
// Nothing a batch claims can take a stream away from the actor feeding it:
//   implausible_incarnation  the incarnation (the actor's start time) lies further ahead of the
//                            learner's clock than Limits::max_clock_ahead_ns
//   sequence_jump            a batch of an unknown writer (0) more than
//                            Limits::max_sequence_jump batches past the expected one (not taken,
//                            not counted as gaps). The stream's own DDS writer, or a writer
//                            binding a resumed stream with its incarnation, may jump further:
//                            its batches in between went to no training (e.g. the old learner's
//                            end-of-run drain); the jump is counted as a resync, not as gaps.
//   stream_conflict          a batch from another DDS writer than the one feeding the stream
//                            while that one is live: it wrote a batch after the other writer
//                            wrote its first one (DDS source timestamps; a contender's stamp is
//                            taken no later than its arrival, so a forged future stamp buys
//                            nothing). Arrival order does not decide: a killed actor's last
//                            batches may still be queued when its restarted process's first
//                            batch arrives, and they were written before it. The stream stays
//                            with its writer, and the conflict is counted. Without timestamps
//                            (0) arrival order decides
// A batch of another writer while the stream's own has been quiet for less than
// Limits::writer_silence is held (check returns kHeld, not a rejection) until that tells: the
// stream's writer sends again (conflict) or stays quiet (the new writer takes the stream over
// from where it stands: a restarted actor process), counted as a restart. Quiet is measured twice, and both must hold: in ingest
// time (the learner's clock, of which a gap between ingest rounds counts at most half the bound:
// a pause of ingest, e.g. a checkpoint, does not make writers quiet, and a slow learner still
// decides within a few rounds) and, with timestamps, in write time (the contender wrote that long
// after the stream's writer last did, whatever the learner's speed). Only the first batch of a
// claim can take the stream over, so the contender's held batches follow in their order.
// Writer 0 means "unknown" (in-process sources): then only the incarnation decides, as above. After a resume the streams know no writer yet; the
// first writer whose batches fit a stream binds it.
struct StreamLimits {
  std::uint64_t max_sequence_jump = std::uint64_t{1} << 32;
  std::uint64_t max_clock_ahead_ns = 60'000'000'000ull;
  std::chrono::steady_clock::duration writer_silence = std::chrono::seconds(1);
};

class BatchValidator {
 public:
  using Clock = std::chrono::steady_clock;
  struct Stream {
    std::uint64_t incarnation = 0;
    std::uint64_t next_sequence = 0;
    // The DDS writer (GUID hash, IncomingBatch::writer) feeding the stream; 0 unknown.
    std::uint64_t writer = 0;
    Clock::time_point last_batch{};
    // Source timestamp of the writer's newest batch [ns since the Unix epoch]; 0 unknown.
    std::uint64_t last_written_ns = 0;
    // Another writer claiming the stream: since when (arrival, ingest time), when it wrote the
    // claim's first batch and its newest one [ns since the Unix epoch; 0 unknown], and the
    // sequence number of the claim's first batch (the only one that can take the stream over).
    std::uint64_t contender = 0;
    Clock::time_point contender_since{};
    std::uint64_t contender_written_ns = 0;
    std::uint64_t contender_latest_ns = 0;
    std::uint64_t contender_first_sequence = 0;
  };
  // What check() returns for a batch that waits (LearnerService holds it and checks it again).
  static constexpr const char* kHeld = "held";
  using Limits = StreamLimits;
  // Limits from the service config: a jump is at most what a resume from the oldest kept
  // periodic checkpoint can skip, plus slack; a writer is silent after two heartbeat periods.
  static Limits limits_for(const config::ServiceConfig& service);

  BatchValidator(std::string run_id, std::uint64_t environment_hash, Limits limits = {})
      : run_id_(std::move(run_id)), environment_hash_(environment_hash), limits_(limits) {}
  // Empty when accepted; otherwise the reason. `writer` is the sample's writer identity and
  // `written_ns` its source timestamp (0 unknown), `now` and `wall_clock_ns` (ns since the Unix
  // epoch) the learner's clocks.
  std::optional<std::string> check(const TransitionBatchHeader& header, std::uint64_t writer, Clock::time_point now,
                                   std::uint64_t wall_clock_ns, std::uint64_t written_ns = 0);
  std::optional<std::string> check(const TransitionBatchHeader& header, std::uint64_t writer = 0);
  // Called once per round of ingest (before its batches are checked).
  void ingest_round(Clock::time_point now);
  // Counts a batch refused before the stream checks (its steps failed check_steps).
  void count_rejection(const std::string& reason) { ++rejections_[reason]; }
  std::uint64_t sequence_gaps() const { return sequence_gaps_; }
  std::uint64_t actor_restarts() const { return actor_restarts_; }
  std::uint64_t sequence_resyncs() const { return sequence_resyncs_; }
  const std::map<std::string, std::uint64_t>& rejections() const { return rejections_; }
  const std::map<std::uint32_t, Stream>& streams() const { return streams_; }
  // Restores streams of a checkpoint (without writers); a stream whose incarnation is not
  // plausible at `wall_clock_ns`, or whose actor id is not below `max_actors`, is dropped and
  // named in the returned list (a poisoned table must not outlive the resume).
  std::vector<std::string> restore(const std::map<std::uint32_t, Stream>& streams, std::uint64_t gaps,
                                   std::uint32_t max_actors, std::uint64_t wall_clock_ns);

 private:
  std::optional<std::string> reject(const std::string& reason) {
    ++rejections_[reason];
    return reason;
  }
  std::string run_id_;
  std::uint64_t environment_hash_;
  Limits limits_;
  Clock::time_point last_round_{};
  Clock::duration paused_{};
  std::map<std::uint32_t, Stream> streams_;
  std::uint64_t sequence_gaps_ = 0;
  std::uint64_t actor_restarts_ = 0;
  std::uint64_t sequence_resyncs_ = 0;
  std::map<std::string, std::uint64_t> rejections_;
};

// ns since the Unix epoch on the system clock (an actor's incarnation is its start on that clock).
std::uint64_t wall_clock_ns();

struct LearnerOptions {
  config::RunConfig config;
  std::uint64_t seed = 0;
  // Steps to ingest before the learner finishes (defaults to config.total_steps()).
  std::uint64_t total_steps = 0;
  int workers = 2;
  std::string run_id;
  // Periodic checkpoints and the final files go here (empty: none written).
  std::string run_directory;
};

class LearnerService {
 public:
  LearnerService(const LearnerOptions& options, TransitionSource& source, PolicyPublisher& publisher,
                 LearnerReporter& reporter);
  // Continues from a checkpoint of this learner (run id, policy versions, replay, counters).
  // `total_steps` 0 keeps the stored target; `workers` unset keeps the stored thread count (any
  // count up to the run's minibatch shares continues bit for bit). Throws CheckpointError.
  static std::unique_ptr<LearnerService> resume(const std::string& checkpoint_path, std::uint64_t total_steps,
                                                TransitionSource& source, PolicyPublisher& publisher,
                                                LearnerReporter& reporter, std::optional<int> workers = std::nullopt);
  ~LearnerService();

  // Ingests and trains until the step target is reached and its updates are done, or `stop`.
  // Returns true when the target was reached.
  bool run(const std::atomic<bool>& stop);
  // Publishes the current actor under the next policy version, on both streams, and returns the
  // deployed snapshot. A learner whose networks are not finite publishes nothing: it rolls back
  // (see diverged()) and returns the snapshot it would have replaced, unpublished, with
  // policy_version 0.
  policy::PolicySnapshot publish_policy();

  checkpoint::CheckpointHeader checkpoint_header() const;
  void write_checkpoint(const std::string& path) const;
  // run_directory/policy.pb, then the final-policy marker (kFinalPolicyMarker), then
  // run_directory/checkpoint.pb.
  void write_final_files();
  // Written into the run directory once policy.pb holds the last policy of this learner (the
  // run's final one when the run finished), before the 235 MB checkpoint.pb: deploy/train.sh
  // runs the final evaluation beside that write instead of after the learner's exit. Its text:
  // "policy_version V training_step S". A learner removes a marker left by an earlier segment of
  // its run when it starts (remove_final_policy_marker). Failing to write it only costs that
  // overlap: it is logged, and the checkpoint is written all the same.
  static constexpr const char* kFinalPolicyMarker = "final-policy.ready";
  static void remove_final_policy_marker(const std::string& run_directory);

  // Where periodic checkpoints, the final files and the policy-version reservation go (a
  // resumed learner keeps its run directory, and continues above the versions reserved there).
  void set_run_directory(const std::string& directory);
  // Versions are reserved this many at a time (one small fsync'ed file per block).
  static constexpr std::uint64_t kPolicyVersionBlock = 1000;
  const std::string& run_id() const { return run_id_; }
  std::uint64_t inserted_steps() const { return inserted_; }
  std::uint64_t policy_version() const { return policy_version_; }
  const Td3& td3() const { return *td3_; }
  const ReplayBuffer& replay() const { return *replay_; }
  const BatchValidator& validator() const { return validator_; }
  std::uint64_t rejected_steps() const { return rejected_steps_; }
  const config::RunConfig& config() const { return config_; }

  // Divergence guard: a non-finite loss or network parameter is never published or
  // checkpointed. The learner rolls TD3 back to its last good state (kept in memory at every
  // policy it published, and at the start), reports "diverged" on the status topic and counts
  // the event; after kMaxRollbacks rollbacks without a good policy in between it stops
  // updating for good (halted) and reports "diverged" until stopped.
  static constexpr int kMaxRollbacks = 3;
  std::uint64_t divergences() const { return divergences_; }
  bool halted() const { return halted_; }
  // Whether every network (actor, critics and their targets) is finite.
  bool networks_finite() const;

  // Where the learner's wall time went in this process [s]: TD3 updates (with policy
  // publishing), taking and validating transitions, waiting with nothing to do (data starved),
  // and periodic checkpoints. Also in the metrics as time_*_s.
  struct TimeShares {
    double updates_s = 0, ingest_s = 0, waiting_s = 0, checkpoints_s = 0;
  };
  const TimeShares& time_shares() const { return time_; }

 private:
  struct Resumed {};
  LearnerService(const checkpoint::CheckpointHeader& header, const std::string& path, std::uint64_t total_steps,
                 TransitionSource& source, PolicyPublisher& publisher, LearnerReporter& reporter, Resumed,
                 std::optional<int> workers);
  void ingest(std::vector<IncomingBatch>& batches);
  void ingest(IncomingBatch& batch);
  // Batches of a second writer waiting for its claim on a stream to be decided (kHeld). A
  // restarted actor on an idle host writes several hundred batches a second, and the claim
  // waits for the writer silence (two heartbeat periods): 256 batches of 32 steps overflowed
  // within it on a quiet machine and refused the restarted actor's batches as stream_conflict.
  // Bounded in steps, whatever service.transitions_per_batch is: 131,072 steps (2,048 batches
  // of 64) hold seconds of it in about 60 MB.
  static constexpr std::size_t kMaxHeldSteps = 131072;
  std::deque<IncomingBatch> held_;
  std::size_t held_steps_ = 0;
  void roll_back(const std::string& why);
  void keep_last_good();
  // publish_policy(), the deployed snapshot included when `with_deployed`; returns the snapshot
  // that went out on the deployed stream, or the behaviour one when none did.
  policy::PolicySnapshot publish(bool with_deployed);
  void report(bool force);
  bool updates_done() const;

  config::RunConfig config_;
  std::uint64_t seed_ = 0;
  int workers_ = 2;
  std::string run_id_;
  std::string run_directory_;
  std::uint64_t environment_hash_ = 0;
  std::uint64_t total_steps_ = 0;
  TransitionSource& source_;
  PolicyPublisher& publisher_;
  LearnerReporter& reporter_;
  std::unique_ptr<Td3> td3_;
  std::unique_ptr<ReplayBuffer> replay_;
  // The networks' diagnostics in each metrics report (l2f/learner/diagnostics.hpp).
  std::unique_ptr<TrainingProbe> probe_;
  UpdateSchedule schedule_;
  SampleToInsertLimiter limiter_;
  BatchValidator validator_;
  TransitionBounds bounds_;
  RateLimitedLog rejection_log_;
  std::uint64_t inserted_ = 0;
  std::uint64_t rejected_steps_ = 0;
  std::uint64_t surplus_steps_ = 0;
  std::uint64_t policy_version_ = 0;
  std::uint64_t actor_updates_at_last_publish_ = 0;
  std::uint64_t actor_updates_at_last_deployed_ = 0;
  std::uint64_t next_checkpoint_step_ = 0;
  // Periodic checkpoints are serialized here and written by this writer's thread while
  // training goes on; the final checkpoint waits for it.
  BackgroundCheckpointWriter checkpoint_writer_;
  std::uint64_t checkpoint_failures_ = 0;
  // Waits for the periodic checkpoint in flight; a failure is logged and counted
  // (checkpoint_failures metric), not fatal.
  void finish_periodic_checkpoint();
  double wall_before_s_ = 0;
  TimeShares time_;
  bool resumed_ = false;
  checkpoint::Td3State last_good_;
  std::uint64_t divergences_ = 0;
  int rollbacks_since_good_ = 0;
  bool halted_ = false;
  std::uint64_t versions_reserved_ = 0;
  void continue_above_reserved_versions();
  std::chrono::steady_clock::time_point started_;
  // Metrics over the last period.
  std::chrono::steady_clock::time_point last_report_;
  std::uint64_t inserted_at_last_report_ = 0;
  double critic_loss_sum_ = 0, actor_loss_sum_ = 0;
  std::uint64_t critic_loss_count_ = 0, actor_loss_count_ = 0;
  double policy_lag_sum_ = 0;
  std::uint64_t policy_lag_count_ = 0;
  double episode_steps_sum_ = 0;
  std::uint64_t episodes_ = 0;
  // Episodes ended since the last report, by the Termination their final state shows (kNone:
  // claimed but not shown), and truncated; the limits come from the run's config.
  TerminationLimits<float> termination_limits_;
  std::array<std::uint64_t, 6> terminated_by_{};
  std::uint64_t truncated_ = 0;
  std::map<std::uint32_t, std::uint64_t> last_step_in_episode_;
};

}  // namespace l2f::learner
