// The learner service with in-process fakes of its transport: validation of incoming batches,
// the update ratio, the policy cadence, and an exact resume of its counters.
#include "l2f/learner/service.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <thread>

#include "l2f/actor/actor.hpp"
#include "l2f/config.hpp"
#include "../support/file_bytes.hpp"
#include "../support/scratch_directory.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/policy.hpp"

namespace l2f::learner {
namespace {

config::RunConfig small_config() {
  auto c = config::parse_text(R"(
    td3 { actor { hidden_width: 8 } critic { hidden_width: 8 } batch_size: 32
          critic_warmup_steps: 500 actor_warmup_steps: 1000 replay_capacity: 20000 }
    service { policy_publish_interval_actor_updates: 10 checkpoint_interval_steps: 0 }
    total_steps: 4000)");
  config::validate(c);
  return c;
}

// Batches queued by the test, handed out as the service asks.
class FakeSource final : public TransitionSource {
 public:
  std::deque<IncomingBatch> queue;
  std::size_t take(std::vector<IncomingBatch>& out, std::size_t max_batches) override {
    if (on_take) on_take(max_batches);
    out.clear();
    while (!queue.empty() && out.size() < max_batches) {
      out.push_back(std::move(queue.front()));
      queue.pop_front();
    }
    return out.size();
  }
  void wait(std::chrono::milliseconds) override {
    ++waits;
    if (on_wait) on_wait();
  }
  int waits = 0;
  // Runs on the service's thread whenever it waits for data.
  std::function<void()> on_wait;
  // Runs on the service's thread whenever it takes batches, with the most it asked for.
  std::function<void(std::size_t)> on_take;
};
class FakePublisher final : public PolicyPublisher {
 public:
  std::vector<policy::PolicySnapshot> published, behaviour;  // deployed, and the actors' policies
  void publish(const policy::PolicySnapshot* d, const policy::PolicySnapshot& b) override {
    if (d != nullptr) published.push_back(*d);
    behaviour.push_back(b);
  }
};
class FakeReporter final : public LearnerReporter {
 public:
  void heartbeat(const std::string& state, std::uint64_t, std::uint64_t) override {
    ++states[state];
    if (std::this_thread::get_id() != constructed_on) ++from_other_threads[state];
  }
  std::map<std::string, int> states;
  std::map<std::string, int> from_other_threads;  // heartbeats not sent by the service's thread
  std::thread::id constructed_on = std::this_thread::get_id();
  void metrics(std::uint64_t, const std::vector<std::pair<std::string, double>>& v) override {
    last = v;
    for (const auto& [key, value] : v) sums[key] += value;
  }
  std::vector<std::pair<std::string, double>> last;
  // Each metric summed over the reports (for the per-report counts).
  std::map<std::string, double> sums;
};

// Steps from a real actor with a constant policy, cut into batches of `steps_per_batch`.
// `statistics`, when given, receives the actor's episode statistics.
std::vector<IncomingBatch> actor_batches(const std::string& run_id, std::uint64_t hash, std::uint32_t actor_id,
                                         int steps, std::size_t steps_per_batch,
                                         actor::ActorStatistics* statistics = nullptr,
                                         const config::EnvironmentConfig& environment = {}) {
  actor::VectorAdder adder;
  actor::ActorOptions options;
  options.actor_id = actor_id;
  options.seed = actor_id;
  actor::QuadrotorActor a(environment_parameters<float>(environment), options, &adder);
  auto p = std::make_shared<actor::VersionedPolicy>();
  p->version = 1;
  p->act = [](const Eigen::MatrixXf&, Eigen::MatrixXf& actions) { actions.setConstant(0.33f); };
  a.set_policy(p);
  for (int t = 0; t < steps; ++t) a.step();
  if (statistics != nullptr) *statistics = a.take_statistics();
  std::vector<IncomingBatch> batches;
  for (std::size_t k = 0; k < adder.steps.size(); k += steps_per_batch) {
    IncomingBatch b;
    b.header.run_id = run_id;
    b.header.actor_id = actor_id;
    b.header.environment_hash = hash;
    b.header.policy_version = 1;
    b.header.batch_sequence_number = batches.size();
    b.header.actor_incarnation = 77;
    b.steps.assign(adder.steps.begin() + static_cast<long>(k),
                   adder.steps.begin() + static_cast<long>(std::min(adder.steps.size(), k + steps_per_batch)));
    batches.push_back(std::move(b));
  }
  return batches;
}

// A service on small_config() with in-process fakes; `total_steps` 0 keeps the config's.
struct ServiceUnderTest {
  explicit ServiceUnderTest(const std::string& run_id, std::uint64_t total_steps = 0,
                            const std::function<void(config::RunConfig&)>& adjust = {}) {
    LearnerOptions options;
    options.config = small_config();
    if (adjust) adjust(options.config);
    options.run_id = run_id;
    options.workers = 1;
    options.total_steps = total_steps;
    hash = config::environment_hash(options.config.environment());
    service = std::make_unique<LearnerService>(options, source, publisher, reporter);
  }
  void queue(const std::string& run_id, std::uint64_t environment_hash, std::uint32_t actor_id, int steps,
             std::size_t steps_per_batch) {
    for (auto& b : actor_batches(run_id, environment_hash, actor_id, steps, steps_per_batch))
      source.queue.push_back(std::move(b));
  }
  bool run() {
    std::atomic<bool> stop{false};
    return service->run(stop);
  }
  FakeSource source;
  FakePublisher publisher;
  FakeReporter reporter;
  std::uint64_t hash = 0;
  std::unique_ptr<LearnerService> service;
};

// A batch header of actor 3 in run "run-a", environment hash 42.
TransitionBatchHeader header_of_actor_3() {
  TransitionBatchHeader h;
  h.run_id = "run-a";
  h.environment_hash = 42;
  h.actor_id = 3;
  return h;
}

TEST(BatchValidator, RejectsForeignRunsEnvironmentsAndOldBatchesCountsGaps) {
  BatchValidator v("run-a", 42);
  auto h = header_of_actor_3();
  h.batch_sequence_number = 0;
  EXPECT_FALSE(v.check(h));
  h.batch_sequence_number = 1;
  EXPECT_FALSE(v.check(h));
  h.batch_sequence_number = 4;  // 2 and 3 missing
  EXPECT_FALSE(v.check(h));
  EXPECT_EQ(v.sequence_gaps(), 2u);
  h.batch_sequence_number = 3;
  EXPECT_EQ(v.check(h).value_or(""), "out_of_order");
  h.batch_sequence_number = 5;
  h.run_id = "run-b";
  EXPECT_EQ(v.check(h).value_or(""), "foreign_run");
  h.run_id = "run-a";
  h.environment_hash = 7;
  EXPECT_EQ(v.check(h).value_or(""), "environment_mismatch");
  EXPECT_EQ(v.streams().at(3).next_sequence, 5u);
}

TEST(BatchValidator, RestartedActorStartsANewStream) {
  BatchValidator v("run-a", 42);
  auto h = header_of_actor_3();
  h.actor_incarnation = 1000;
  for (std::uint64_t k = 0; k < 10; ++k) {
    h.batch_sequence_number = k;
    ASSERT_FALSE(v.check(h));
  }
  // Killed and started again with the same id: numbering restarts at 0 in a new incarnation.
  h.actor_incarnation = 2000;
  h.batch_sequence_number = 0;
  EXPECT_FALSE(v.check(h)) << "first batch of the restarted actor";
  h.batch_sequence_number = 1;
  EXPECT_FALSE(v.check(h));
  EXPECT_EQ(v.sequence_gaps(), 0u);
  EXPECT_EQ(v.actor_restarts(), 1u);
  EXPECT_EQ(v.streams().at(3).incarnation, 2000u);
  EXPECT_EQ(v.streams().at(3).next_sequence, 2u);
  // A late batch of the dead incarnation is rejected, not mixed into the new stream.
  h.actor_incarnation = 1000;
  h.batch_sequence_number = 10;
  EXPECT_EQ(v.check(h).value_or(""), "stale_incarnation");
  // A restart whose first batches were lost counts them as gaps.
  h.actor_incarnation = 3000;
  h.batch_sequence_number = 3;
  EXPECT_FALSE(v.check(h));
  EXPECT_EQ(v.sequence_gaps(), 3u) << "batches 0, 1, 2 of the third incarnation";
  EXPECT_EQ(v.rejections().at("stale_incarnation"), 1u);
}

// The attack of a stranger claiming actor 3's stream with an incarnation and a sequence number
// at the top of the range: refused, and the real actor's batches go on being taken.
TEST(BatchValidator, ImplausibleIncarnationAndSequenceJumpsCannotTakeAStream) {
  BatchValidator v("run-a", 42);
  auto h = header_of_actor_3();
  h.actor_incarnation = wall_clock_ns() - 1'000'000'000ull;
  for (std::uint64_t k = 0; k < 5; ++k) {
    h.batch_sequence_number = k;
    ASSERT_FALSE(v.check(h));
  }
  auto attack = h;
  attack.actor_incarnation = ~std::uint64_t{0};
  attack.batch_sequence_number = ~std::uint64_t{0} - 255;
  EXPECT_EQ(v.check(attack).value_or(""), "implausible_incarnation");
  attack.actor_incarnation = h.actor_incarnation;
  EXPECT_EQ(v.check(attack).value_or(""), "sequence_jump");
  for (std::uint64_t k = 5; k < 10; ++k) {
    h.batch_sequence_number = k;
    EXPECT_FALSE(v.check(h)) << "real batch " << k << " after the attack";
  }
  EXPECT_EQ(v.sequence_gaps(), 0u);
  EXPECT_EQ(v.actor_restarts(), 0u);
  EXPECT_EQ(v.streams().at(3).incarnation, h.actor_incarnation);
  EXPECT_EQ(v.rejections().at("implausible_incarnation"), 1u);
  EXPECT_EQ(v.rejections().at("sequence_jump"), 1u);
}

TEST(BatchValidator, LimitsFollowTheServiceConfig) {
  config::ServiceConfig service;
  service.set_checkpoint_interval_steps(64000);
  service.set_checkpoints_kept(3);
  service.set_transitions_per_batch(64);
  service.set_heartbeat_interval_s(0.25);
  const auto limits = BatchValidator::limits_for(service);
  EXPECT_EQ(limits.max_sequence_jump, 4u * 1000u + 1000u) << "a resume from the oldest kept checkpoint, plus slack";
  EXPECT_EQ(limits.writer_silence, std::chrono::milliseconds(500));
}

// Two DDS writers claim actor 3: the second is a conflict while the first is live, and takes
// the stream over (a restarted actor process) only once the first has gone silent.
TEST(BatchValidator, SecondWriterIsAConflictUntilTheFirstIsSilent) {
  BatchValidator::Limits limits;
  limits.writer_silence = std::chrono::seconds(1);
  BatchValidator v("run-a", 42, limits);
  const auto t0 = BatchValidator::Clock::now();
  const std::uint64_t wall = wall_clock_ns();
  auto real = header_of_actor_3();
  real.actor_incarnation = wall - 5'000'000'000ull;
  auto stranger = real;
  stranger.actor_incarnation = wall;
  stranger.batch_sequence_number = 0;
  for (std::uint64_t k = 0; k < 3; ++k) {
    real.batch_sequence_number = k;
    ASSERT_FALSE(v.check(real, 11, t0 + std::chrono::milliseconds(100 * k), wall));
  }
  // Writer 11 was heard 100 ms ago: writer 99's batch waits to see whether 11 is still live.
  EXPECT_EQ(v.check(stranger, 99, t0 + std::chrono::milliseconds(300), wall).value_or(""), BatchValidator::kHeld);
  real.batch_sequence_number = 3;
  EXPECT_FALSE(v.check(real, 11, t0 + std::chrono::milliseconds(400), wall)) << "the live writer keeps its stream";
  EXPECT_EQ(v.check(stranger, 99, t0 + std::chrono::milliseconds(450), wall).value_or(""), "stream_conflict");
  EXPECT_EQ(v.streams().at(3).writer, 11u);
  // Writer 11 silent for more than a second: writer 99 (a restarted actor) takes over.
  stranger.batch_sequence_number = 5;
  EXPECT_FALSE(v.check(stranger, 99, t0 + std::chrono::milliseconds(1500), wall));
  EXPECT_EQ(v.streams().at(3).writer, 99u);
  EXPECT_EQ(v.streams().at(3).next_sequence, 6u);
  EXPECT_EQ(v.actor_restarts(), 1u);
  EXPECT_EQ(v.sequence_gaps(), 0u) << "a takeover starts where the new writer stands";
  EXPECT_EQ(v.rejections().at("stream_conflict"), 1u);
}

// Actor 3's stream fed by writer 11 (incarnation 5 s old), and a second writer's header for
// actor 3 (incarnation `second_age_ms` old); silence bound 1 s; clocks as the tests set them.
class TwoWritersOfActor3 : public ::testing::Test {
 protected:
  static BatchValidator::Limits one_second_silence() {
    BatchValidator::Limits limits;
    limits.writer_silence = std::chrono::seconds(1);
    return limits;
  }
  TransitionBatchHeader second_writer(std::uint64_t age_ms) const {
    auto h = first;
    h.actor_incarnation = wall - age_ms * ms;
    h.batch_sequence_number = 0;
    return h;
  }
  static constexpr std::uint64_t ms = 1'000'000ull;
  BatchValidator v{"run-a", 42, one_second_silence()};
  const BatchValidator::Clock::time_point t0 = BatchValidator::Clock::now();
  const std::uint64_t wall = wall_clock_ns();
  TransitionBatchHeader first = [this] {
    auto h = header_of_actor_3();
    h.actor_incarnation = wall - 5000 * ms;
    return h;
  }();
};

// A killed actor's last batches may be taken after its restarted process's first one: they
// were written before it (DDS source timestamps), so they are no conflict. The new writer's
// batches wait until the old writer has been silent, then take the stream over in order:
// nothing of either process is refused.
TEST_F(TwoWritersOfActor3, KilledWritersBacklogAfterTheRestartedOnesFirstBatchIsNoConflict) {
  auto& old_process = first;
  auto restarted = second_writer(200);
  for (std::uint64_t k = 0; k < 3; ++k) {
    old_process.batch_sequence_number = k;
    ASSERT_FALSE(v.check(old_process, 11, t0 + std::chrono::milliseconds(10 * k), wall, wall - (400 - k) * ms));
  }
  EXPECT_EQ(v.check(restarted, 99, t0 + std::chrono::milliseconds(40), wall, wall - 100 * ms).value_or(""),
            BatchValidator::kHeld);
  // The killed writer's queued batches, written before the restart, arrive after it.
  for (std::uint64_t k = 3; k < 6; ++k) {
    old_process.batch_sequence_number = k;
    EXPECT_FALSE(v.check(old_process, 11, t0 + std::chrono::milliseconds(50 + k), wall, wall - (400 - k) * ms))
        << "queued batch " << k << " of the killed writer";
  }
  EXPECT_EQ(v.check(restarted, 99, t0 + std::chrono::milliseconds(500), wall, wall - 100 * ms).value_or(""),
            BatchValidator::kHeld)
      << "the old writer was heard less than the silence bound ago";
  EXPECT_EQ(v.check(restarted, 99, t0 + std::chrono::milliseconds(1100), wall, wall - 100 * ms).value_or(""),
            BatchValidator::kHeld)
      << "quiet for the silence bound of ingest time, but not of write time (295 ms)";
  // The restarted process writes on; its batch 1, written 1095 ms after the old writer's last
  // one, waits behind batch 0 (held first), which then takes the stream over.
  restarted.batch_sequence_number = 1;
  const std::uint64_t later = wall + 1100 * ms;
  EXPECT_EQ(v.check(restarted, 99, t0 + std::chrono::milliseconds(1110), later, wall + 700 * ms).value_or(""),
            BatchValidator::kHeld)
      << "only the claim's first batch takes the stream over";
  restarted.batch_sequence_number = 0;
  EXPECT_FALSE(v.check(restarted, 99, t0 + std::chrono::milliseconds(1120), later, wall - 100 * ms));
  restarted.batch_sequence_number = 1;
  EXPECT_FALSE(v.check(restarted, 99, t0 + std::chrono::milliseconds(1120), later, wall + 700 * ms));
  EXPECT_EQ(v.streams().at(3).writer, 99u);
  EXPECT_EQ(v.streams().at(3).next_sequence, 2u);
  EXPECT_EQ(v.actor_restarts(), 1u);
  EXPECT_EQ(v.sequence_gaps(), 0u);
  EXPECT_TRUE(v.rejections().empty()) << "rejections: " << v.rejections().size();
}

// A learner whose ingest rounds are far apart (a sanitizer build, a busy host) still hands a
// stream to a restarted actor: of each gap between rounds half the silence bound counts, so the
// takeover comes a few rounds after the old writer's last batch, not never.
TEST_F(TwoWritersOfActor3, SlowLearnerStillHandsTheStreamOver) {
  auto& old_process = first;
  auto restarted = second_writer(100);
  const auto round = std::chrono::seconds(2);
  v.ingest_round(t0);
  ASSERT_FALSE(v.check(old_process, 11, t0, wall, wall - 1000 * ms));
  int rounds = 0;
  std::optional<std::string> outcome = std::string(BatchValidator::kHeld);
  while (outcome && *outcome == BatchValidator::kHeld && rounds < 10) {
    ++rounds;
    const auto now = t0 + rounds * round;
    const std::uint64_t wall_now = wall + static_cast<std::uint64_t>(rounds) * 2000 * ms;
    v.ingest_round(now);
    outcome = v.check(restarted, 99, now, wall_now, wall_now - 10 * ms);
  }
  EXPECT_FALSE(outcome) << "after " << rounds << " rounds 2 s apart: " << outcome.value_or("");
  EXPECT_EQ(rounds, 2) << "rounds until the takeover (0.5 s of ingest time each, silence 1 s)";
  EXPECT_EQ(v.streams().at(3).writer, 99u);
  EXPECT_EQ(v.actor_restarts(), 1u);
}

// With source timestamps, a writer that writes after a stranger's claim is live however the
// batches are ordered on arrival, and a stranger's stamp from the future counts as its arrival.
TEST_F(TwoWritersOfActor3, StrangerIsAConflictByWhenTheLiveWriterWrote) {
  auto& real = first;
  const auto stranger = second_writer(0);
  real.batch_sequence_number = 0;
  ASSERT_FALSE(v.check(real, 11, t0, wall, wall - 300 * ms));
  // Stamped an hour ahead: taken as written at its arrival (wall).
  EXPECT_EQ(v.check(stranger, 99, t0 + std::chrono::milliseconds(10), wall, wall + 3'600'000 * ms).value_or(""),
            BatchValidator::kHeld);
  real.batch_sequence_number = 1;
  EXPECT_FALSE(v.check(real, 11, t0 + std::chrono::milliseconds(20), wall, wall + 5 * ms));
  EXPECT_EQ(v.check(stranger, 99, t0 + std::chrono::milliseconds(30), wall, wall + 3'600'000 * ms).value_or(""),
            "stream_conflict");
  EXPECT_EQ(v.streams().at(3).writer, 11u);
  EXPECT_EQ(v.actor_restarts(), 0u);
  EXPECT_EQ(v.rejections().at("stream_conflict"), 1u);
}

// After a resume the actor's DDS writer binds its stream with the stored incarnation, however
// far its numbering ran on while no learner trained on it: a resync, not gaps, not a refusal.
TEST(BatchValidator, ResumedStreamIsBoundByItsActorsWriterAcrossAJump) {
  BatchValidator::Limits limits;
  limits.max_sequence_jump = 100;
  BatchValidator v("run-a", 42, limits);
  const std::uint64_t wall = wall_clock_ns();
  v.restore({{3, BatchValidator::Stream{wall - 1000, 50}}}, 0, 256, wall);
  auto h = header_of_actor_3();
  h.actor_incarnation = wall - 1000;
  h.batch_sequence_number = 200'050;
  EXPECT_FALSE(v.check(h, 17));
  EXPECT_EQ(v.streams().at(3).writer, 17u);
  EXPECT_EQ(v.sequence_resyncs(), 1u);
  EXPECT_EQ(v.sequence_gaps(), 0u);
  h.batch_sequence_number = 200'052;
  EXPECT_FALSE(v.check(h, 17));
  EXPECT_EQ(v.sequence_gaps(), 1u);
  // An unknown writer may not jump that far.
  h.batch_sequence_number = 400'000;
  EXPECT_EQ(v.check(h, 0).value_or(""), BatchValidator::kHeld) << "another writer while 17 was just heard";
}

TEST(BatchValidator, RestoreDropsImplausibleStreams) {
  BatchValidator v("run-a", 42);
  const std::uint64_t wall = wall_clock_ns();
  std::map<std::uint32_t, BatchValidator::Stream> streams;
  streams[0] = BatchValidator::Stream{wall - 1000, 17};
  streams[1] = BatchValidator::Stream{~std::uint64_t{0}, ~std::uint64_t{0} - 255};
  streams[300] = BatchValidator::Stream{wall - 1000, 3};
  const auto dropped = v.restore(streams, 0, 256, wall);
  ASSERT_EQ(dropped.size(), 2u);
  EXPECT_EQ(v.streams().size(), 1u);
  EXPECT_EQ(v.streams().at(0).next_sequence, 17u);
  // A fresh actor 1 is taken at once.
  auto h = header_of_actor_3();
  h.actor_id = 1;
  h.actor_incarnation = wall;
  EXPECT_FALSE(v.check(h));
}

// Finite but absurd steps (the issue's attack batch) are refused by reason before they reach
// the replay buffer, and training goes on with finite losses.
TEST(LearnerService, AbsurdStepsAreRefusedByReasonAndTrainingGoesOn) {
  ServiceUnderTest t("absurd-run");
  auto batches = actor_batches("absurd-run", t.hash, 0, 4000, 50);
  auto poisoned = [&](std::uint64_t sequence, const std::function<void(StepRecord&)>& change) {
    IncomingBatch b = batches[1];
    b.header.actor_id = 1;
    b.header.batch_sequence_number = sequence;
    for (auto& step : b.steps) {
      step.actor_id = 1;
      change(step);
    }
    return b;
  };
  t.source.queue.push_back(poisoned(0, [](StepRecord& s) { s.reward = -1e30f; }));
  t.source.queue.push_back(poisoned(1, [](StepRecord& s) { s.critic_observation[2] = 1e30f; }));
  t.source.queue.push_back(poisoned(2, [](StepRecord& s) { s.actor_state[4] = 1000; }));
  t.source.queue.push_back(poisoned(3, [](StepRecord& s) { s.actor_state[13] = 1e9f; }));
  t.source.queue.push_back(poisoned(4, [](StepRecord& s) { s.reward = 1e6f; }));
  t.source.queue.push_back(poisoned(5, [](StepRecord& s) { s.action[0] = 2; }));
  for (auto& b : batches) t.source.queue.push_back(std::move(b));
  ASSERT_TRUE(t.run());
  const auto& service = *t.service;
  EXPECT_EQ(service.rejected_steps(), 6u * 50u);
  EXPECT_EQ(service.validator().rejections().at("reward_not_constant"), 2u);
  EXPECT_EQ(service.validator().rejections().at("out_of_bounds"), 3u);
  EXPECT_EQ(service.validator().rejections().at("action_range"), 1u);
  EXPECT_EQ(service.validator().streams().count(1), 0u) << "refused batches open no stream";
  EXPECT_EQ(service.inserted_steps(), 4000u);
  double critic_loss = std::nan(""), start_q = std::nan(""), saturation = std::nan("");
  for (const auto& [key, value] : t.reporter.last) {
    if (key == "critic_loss") critic_loss = value;
    if (key == "start_q_mean") start_q = value;
    if (key == "actor_saturation") saturation = value;
  }
  EXPECT_TRUE(std::isfinite(critic_loss)) << "critic loss " << critic_loss;
  EXPECT_TRUE(std::isfinite(start_q)) << "start Q " << start_q << " (l2f/learner/diagnostics.hpp)";
  EXPECT_TRUE(saturation >= 0 && saturation <= 1) << "actor saturation " << saturation;
  EXPECT_LT(critic_loss, 1000) << "critic loss of a constant reward of 1 (values below 1 / (1 - gamma) = 100)";
}

// The learner is told only that an episode terminated; its metrics say why, read from the final
// step's next state: the same counts as the actor's own environments reported, by reason. A
// step that claims a termination its state does not show is counted as unexplained.
TEST(LearnerService, CountsEndedEpisodesByTheReasonTheirFinalStateShows) {
  // A position error-integral threshold at which some episodes end by the integral, others by
  // the box.
  const auto tighter = [](config::RunConfig& c) {
    c.mutable_environment()->mutable_termination()->set_position_error_integral_threshold(0.1);
  };
  ServiceUnderTest t("endings-run", 0, tighter);
  config::RunConfig run;
  tighter(run);
  actor::ActorStatistics actor_counts;
  auto batches = actor_batches("endings-run", t.hash, 0, 4000, 50, &actor_counts, run.environment());
  ASSERT_GT(actor_counts.terminated_by_reason(Termination::kPosition), 0u) << "the 0.33 action climbs out of the box";
  ASSERT_GT(actor_counts.terminated_by_reason(Termination::kPositionErrorIntegral), 0u) << "or passes the threshold";
  // Forges one final step: its next state back at the origin, at rest, with no error.
  bool forged = false;
  for (auto& b : batches)
    for (auto& step : b.steps)
      if (!forged && step.terminated) {
        for (int i = 0; i < 20; ++i)
          if (i < layout::kCriticRotation || i >= layout::kCriticLinearVelocity) step.next_critic_observation[i] = 0;
        forged = true;
      }
  ASSERT_TRUE(forged);
  for (auto& b : batches) t.source.queue.push_back(std::move(b));
  ASSERT_TRUE(t.run());
  ASSERT_EQ(t.service->inserted_steps(), 4000u);
  const auto& sums = t.reporter.sums;
  double mismatch = 0, explained = 0;
  for (const Termination reason : kTerminationReasons) {
    const std::string key = std::string("episodes_terminated_") + termination_name(reason);
    ASSERT_TRUE(sums.count(key)) << key << " not reported";
    mismatch += std::abs(sums.at(key) - static_cast<double>(actor_counts.terminated_by_reason(reason)));
    explained += sums.at(key);
  }
  EXPECT_EQ(mismatch, 1.0) << "terminations counted under another reason than the actor's (one forged)";
  EXPECT_EQ(explained, static_cast<double>(actor_counts.terminated) - 1) << "explained terminations";
  EXPECT_EQ(sums.at("episodes_terminated_unexplained"), 1.0) << "the forged final step";
  EXPECT_EQ(sums.at("episodes_truncated"), static_cast<double>(actor_counts.truncated));
  EXPECT_EQ(sums.at("episodes"), static_cast<double>(actor_counts.episodes));
}

// A second writer of a live actor's stream is held until the first has been silent long
// enough; what is held is bounded in steps (LearnerService::kMaxHeldSteps), whatever the batch
// size: of 520 batches of 256 steps, 512 (131,072 steps) wait and the 8 behind them are refused.
// The silence bound (two heartbeat periods) is a minute here, so that no takeover comes before
// every batch is in, however slow the build; the service stops once it has nothing left to take.
TEST(LearnerService, HeldBatchesOfASecondWriterAreBoundedInSteps) {
  ServiceUnderTest t("held-run", 0, [](config::RunConfig& c) { c.mutable_service()->set_heartbeat_interval_s(30); });
  auto first = actor_batches("held-run", t.hash, 0, 100, 50);
  for (auto& b : first) {
    b.writer = 11;
    t.source.queue.push_back(std::move(b));
  }
  constexpr std::size_t kBatches = 520, kStepsPerBatch = 256;
  auto second = actor_batches("held-run", t.hash, 0, static_cast<int>(kBatches * kStepsPerBatch), kStepsPerBatch);
  ASSERT_EQ(second.size(), kBatches);
  for (auto& b : second) {
    b.writer = 99;
    b.header.actor_incarnation = 78;
    t.source.queue.push_back(std::move(b));
  }
  std::atomic<bool> stop{false};
  t.source.on_wait = [&] {
    if (t.source.queue.empty()) stop = true;
  };
  EXPECT_FALSE(t.service->run(stop)) << "stopped before its step target";
  const auto& service = *t.service;
  const auto& rejections = service.validator().rejections();
  ASSERT_EQ(rejections.count("stream_conflict"), 1u) << "no batch was refused";
  EXPECT_EQ(rejections.at("stream_conflict"), kBatches - 512) << "refused batches of the second writer";
  EXPECT_EQ(service.rejected_steps(), (kBatches - 512) * kStepsPerBatch);
  EXPECT_EQ(service.validator().streams().at(0).writer, 11u) << "the first writer keeps its stream";
  EXPECT_EQ(service.inserted_steps(), 100u) << "only the first writer's steps";
}

// A learner driven to non-finite losses (a learning rate of 1e30) publishes and checkpoints
// only finite networks, reports "diverged", rolls back and finally stops updating.
TEST(LearnerService, DivergenceIsNeverPublishedRollsBackAndHalts) {
  LearnerOptions options;
  options.config = small_config();
  options.config.mutable_td3()->set_learning_rate(1e30);
  options.run_id = "diverging-run";
  options.workers = 1;
  FakeSource source;
  FakePublisher publisher;
  FakeReporter reporter;
  LearnerService service(options, source, publisher, reporter);
  for (auto& b : actor_batches("diverging-run", config::environment_hash(options.config.environment()), 0, 4000, 50))
    source.queue.push_back(std::move(b));
  std::atomic<bool> stop{false};
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  source.on_wait = [&] {
    if (service.halted() || std::chrono::steady_clock::now() > deadline) stop = true;
  };
  service.run(stop);
  ASSERT_TRUE(service.halted()) << "no halt after " << service.divergences() << " divergences";
  EXPECT_EQ(service.divergences(), static_cast<std::uint64_t>(LearnerService::kMaxRollbacks) + 1);
  EXPECT_GE(reporter.states["diverged"], LearnerService::kMaxRollbacks + 1);
  EXPECT_TRUE(service.networks_finite()) << "rolled back to the last good networks";
  ASSERT_FALSE(publisher.published.empty());
  for (const auto& snapshot : publisher.published)
    for (const auto& layer : snapshot.layers()) {
      for (float w : layer.weights()) ASSERT_TRUE(std::isfinite(w)) << "version " << snapshot.policy_version();
      for (float b : layer.biases()) ASSERT_TRUE(std::isfinite(b)) << "version " << snapshot.policy_version();
    }
  const std::string dir = "/tmp/l2f-service-diverged-" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  service.set_run_directory(dir);
  service.write_final_files();
  const auto stored = read_checkpoint(dir + "/checkpoint.pb", nullptr);
  for (float p : stored.td3().critics(0).parameters()) ASSERT_TRUE(std::isfinite(p));
  for (float p : stored.td3().actor_target().parameters()) ASSERT_TRUE(std::isfinite(p));
  std::filesystem::remove_all(dir);
}

// A checkpoint whose stream table holds a hijacked stream resumes without it.
TEST(LearnerService, ResumeDoesNotRestoreAPoisonedStreamTable) {
  ServiceUnderTest t("poisoned-run", 2000);
  t.queue("poisoned-run", t.hash, 0, 2000, 50);
  ASSERT_TRUE(t.run());
  const std::string dir = "/tmp/l2f-service-poisoned-" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  auto header = t.service->checkpoint_header();
  auto* stream = header.mutable_service()->mutable_actor_streams(0);
  ASSERT_EQ(stream->actor_id(), 0u);
  stream->set_incarnation(~std::uint64_t{0});
  stream->set_next_batch_sequence_number(~std::uint64_t{0} - 255);
  write_checkpoint(dir + "/checkpoint.pb", header, &t.service->replay());
  FakeSource source2;
  FakePublisher publisher2;
  auto resumed = LearnerService::resume(dir + "/checkpoint.pb", 4000, source2, publisher2, t.reporter);
  EXPECT_EQ(resumed->validator().streams().count(0), 0u) << "the poisoned stream of actor 0 was restored";
  // A fresh actor 0 feeds the resumed learner.
  for (auto& b : actor_batches("poisoned-run", t.hash, 0, 400, 50)) {
    b.header.actor_incarnation = wall_clock_ns();
    // A new process numbers its episodes above the old one's (actor_episode_base).
    for (auto& step : b.steps) step.episode_id += 1'000'000;
    source2.queue.push_back(std::move(b));
  }
  // Stopped from the service's own thread once everything is taken (a second thread reading
  // the queue while the service pops it was a data race: deploy/test.sh --tsan).
  std::atomic<bool> stop{false};
  source2.on_wait = [&] {
    if (source2.queue.empty()) stop = true;
  };
  resumed->run(stop);
  EXPECT_EQ(resumed->rejected_steps(), 0u);
  EXPECT_EQ(resumed->inserted_steps(), 2400u);
  std::filesystem::remove_all(dir);
}

TEST(LearnerService, KeepsTheRatioAndPublishesRisingVersions) {
  ServiceUnderTest t("test-run");
  t.queue("test-run", t.hash, 0, 2500, 50);
  t.queue("test-run", t.hash, 1, 2500, 50);
  const auto& service = *t.service;
  const auto& publisher = t.publisher;
  EXPECT_TRUE(t.run()) << "the step target was not reached";
  EXPECT_EQ(service.inserted_steps(), 4000u);
  // Exactly the updates the paper's schedule gives for 4000 steps.
  EXPECT_EQ(service.td3().critic_updates(), IntervalSchedule({500, 10}).due(4000));
  EXPECT_EQ(service.td3().actor_updates(), IntervalSchedule({1000, 20}).due(4000));
  EXPECT_EQ(service.validator().sequence_gaps(), 0u);
  // The actors' behaviour policy: at the start, then every 10 actor updates, versions rising by one.
  ASSERT_GE(publisher.behaviour.size(), 2u);
  for (std::size_t i = 1; i < publisher.behaviour.size(); ++i)
    EXPECT_EQ(publisher.behaviour[i].policy_version(), publisher.behaviour[i - 1].policy_version() + 1);
  EXPECT_EQ(publisher.behaviour.size(), 1 + service.td3().actor_updates() / 10);
  EXPECT_NO_THROW(policy::verify_snapshot(publisher.behaviour.back()));
  EXPECT_EQ(publisher.behaviour.back().run_id(), "test-run");
  // The deployed policy goes with the first publication, then with every publication 50 or more
  // actor updates after the last one it went with (every fifth here): that version and step.
  ASSERT_GE(service.td3().actor_updates(), 100u) << "too few actor updates to see the deployed interval";
  ASSERT_EQ(publisher.published.size(), 1 + service.td3().actor_updates() / 50);
  for (std::size_t i = 0; i < publisher.published.size(); ++i) {
    EXPECT_EQ(publisher.published[i].policy_version(), publisher.behaviour[5 * i].policy_version()) << "deployed " << i;
    EXPECT_EQ(publisher.published[i].training_step(), publisher.behaviour[5 * i].training_step()) << "deployed " << i;
    EXPECT_NO_THROW(policy::verify_snapshot(publisher.published[i]));
  }
  // Published on request (and at the end of the run): on both streams, one version.
  const auto deployed = t.service->publish_policy();
  EXPECT_EQ(deployed.policy_version(), publisher.behaviour.back().policy_version());
  EXPECT_EQ(publisher.published.back().policy_version(), deployed.policy_version());
}

// The learner takes only the batches the ratio's error bound leaves room for: what it inserts
// passes service.max_ratio_error_steps by less than one batch, however many are waiting.
TEST(LearnerService, TakesOnlyTheBatchesTheRatioBoundLeavesRoomFor) {
  const std::uint64_t max_error = 120, batch_steps = 50;
  ServiceUnderTest t("test-run", 0, [&](config::RunConfig& c) {
    c.mutable_service()->set_max_ratio_error_steps(max_error);
    c.mutable_service()->set_transitions_per_batch(static_cast<std::uint32_t>(batch_steps));
  });
  t.queue("test-run", t.hash, 0, 4000, batch_steps);
  const SampleToInsertLimiter limiter(IntervalSchedule({500, 10}), max_error);
  std::int64_t worst_overshoot = -1'000'000;
  int takes_past_warmup = 0;
  t.source.on_take = [&](std::size_t max_batches) {
    const std::uint64_t inserted = t.service->inserted_steps(), updates = t.service->td3().critic_updates();
    const std::uint64_t headroom = limiter.insert_headroom(inserted, updates);
    ASSERT_GT(headroom, 0u) << "took batches at " << inserted << " steps inserted, " << updates
                            << " critic updates: past the bound";
    if (inserted >= 500) ++takes_past_warmup;
    // How far past the bound the inserted steps would be with every batch asked for taken.
    worst_overshoot = std::max(worst_overshoot, static_cast<std::int64_t>(max_batches * batch_steps) -
                                                    static_cast<std::int64_t>(headroom));
  };
  EXPECT_TRUE(t.run()) << "the step target was not reached";
  EXPECT_EQ(t.service->inserted_steps(), 4000u);
  EXPECT_GT(takes_past_warmup, 20) << "takes after the warm-up";
  EXPECT_LT(worst_overshoot, static_cast<std::int64_t>(batch_steps))
      << "steps past max_ratio_error_steps (" << max_error << ") the learner asked for";
}

TEST(LearnerService, DeploysTheActorTargetAndActsWithTheOnlineActor) {
  ServiceUnderTest t("test-run");
  t.queue("test-run", t.hash, 0, 2500, 50);
  t.queue("test-run", t.hash, 1, 2500, 50);
  ASSERT_TRUE(t.run()) << "the step target was not reached";
  ASSERT_GT(t.service->td3().actor_updates(), 0u);
  t.service->publish_policy();
  const auto& td3 = t.service->td3();
  const Eigen::VectorXf deployed = policy::network_from_snapshot(t.publisher.published.back()).parameters();
  const Eigen::VectorXf behaviour = policy::network_from_snapshot(t.publisher.behaviour.back()).parameters();
  EXPECT_EQ(deployed, td3.actor_target().parameters()) << "the deployed policy is not the actor target";
  EXPECT_EQ(behaviour, td3.actor().parameters()) << "the behaviour policy is not the online actor";
  EXPECT_GT((deployed - behaviour).cwiseAbs().maxCoeff(), 1e-4f)
      << "after " << td3.actor_updates() << " actor updates target and online actor are the same";
}

TEST(LearnerService, ForeignRunIsRejectedAndCounted) {
  ServiceUnderTest t("mine", 100);
  t.queue("theirs", t.hash, 0, 60, 20);
  t.queue("mine", t.hash + 1, 1, 60, 20);
  t.queue("mine", t.hash, 2, 100, 20);
  const auto& service = *t.service;
  EXPECT_TRUE(t.run());
  EXPECT_EQ(service.rejected_steps(), 120u) << "steps of the foreign run and the foreign environment";
  EXPECT_EQ(service.validator().rejections().at("foreign_run"), 3u);
  EXPECT_EQ(service.validator().rejections().at("environment_mismatch"), 3u);
  EXPECT_EQ(service.inserted_steps(), 100u);
}

TEST(LearnerService, CheckpointResumesCountersVersionsAndReplay) {
  ServiceUnderTest t("resume-run", 2000);
  t.queue("resume-run", t.hash, 0, 2000, 50);
  const auto& service = *t.service;
  auto& reporter = t.reporter;
  ASSERT_TRUE(t.run());
  // A run directory of its own: a resumed learner keeps its policy-version reservation there.
  const std::string dir = "/tmp/l2f-service-test-" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/checkpoint.pb";
  service.write_checkpoint(path);
  FakeSource source2;
  FakePublisher publisher2;
  auto resumed = LearnerService::resume(path, 0, source2, publisher2, reporter);
  EXPECT_EQ(resumed->run_id(), "resume-run");
  EXPECT_EQ(resumed->inserted_steps(), service.inserted_steps());
  EXPECT_EQ(resumed->policy_version(), service.policy_version());
  EXPECT_EQ(resumed->td3().critic_updates(), service.td3().critic_updates());
  EXPECT_EQ(resumed->replay().size(), service.replay().size());
  EXPECT_EQ(resumed->validator().streams().at(0).next_sequence, 40u) << "batches of actor 0 seen";
  EXPECT_EQ(resumed->validator().streams().at(0).incarnation, 77u) << "actor incarnation of that stream";
  // The next published version continues above the stored one (never reused).
  EXPECT_EQ(resumed->publish_policy().policy_version(), service.policy_version() + 1);
  for (int i = 0; i < resumed->td3().actor().layer_count(); ++i)
    EXPECT_TRUE(resumed->td3().actor().weights(i).isApprox(service.td3().actor().weights(i), 0))
        << "actor layer " << i << " after resume";
  // The update threads: the stored count unless the resume names one.
  EXPECT_EQ(resumed->td3().workers(), service.td3().workers());
  FakeSource source3;
  FakePublisher publisher3;
  EXPECT_EQ(LearnerService::resume(path, 0, source3, publisher3, reporter, 1)->td3().workers(), 1);
  // A forged thread count is refused before any thread starts.
  auto header = learner::read_checkpoint(path, nullptr);
  header.mutable_service()->set_workers(1'000'000);
  learner::write_checkpoint(dir + "/forged.pb", header, nullptr);
  FakeSource source4;
  FakePublisher publisher4;
  try {
    LearnerService::resume(dir + "/forged.pb", 0, source4, publisher4, reporter);
    ADD_FAILURE() << "a checkpoint asking for 1,000,000 update workers was resumed";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("1000000 update workers, more than 64"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// Replaces t's service with one of run "checkpoint-run" that checkpoints every 500 of its 2000
// steps into `dir` (heartbeat period `heartbeat_s` when > 0), and queues those 2000 steps.
void set_up_periodic_checkpoints(ServiceUnderTest& t, const std::string& dir, double heartbeat_s = 0) {
  LearnerOptions options;
  options.config = small_config();
  options.config.mutable_service()->set_checkpoint_interval_steps(500);
  if (heartbeat_s > 0) options.config.mutable_service()->set_heartbeat_interval_s(heartbeat_s);
  options.run_id = "checkpoint-run";
  options.workers = 1;
  options.total_steps = 2000;
  t.service = std::make_unique<LearnerService>(options, t.source, t.publisher, t.reporter);
  t.service->set_run_directory(dir);
  t.queue("checkpoint-run", t.hash, 0, 2000, 50);
}

// Writing a checkpoint of a full replay buffer takes seconds, longer than the monitor waits
// before calling the learner lost: the service keeps heartbeating from another thread meanwhile.
TEST(LearnerService, HeartbeatsWhileWritingCheckpoints) {
  ServiceUnderTest t("checkpoint-run", 2000);
  const std::string dir = test::scratch_directory("l2f-service-heartbeat");
  // The same service with periodic checkpoints and a heartbeat period far below a write's time.
  set_up_periodic_checkpoints(t, dir, 0.001);
  ASSERT_TRUE(t.run());
  t.service->write_final_files();
  // The periodic checkpoints come before the run's last step: the final checkpoint.pb is that one.
  const auto periodic = list_periodic_checkpoints(dir + "/checkpoints");
  ASSERT_FALSE(periodic.empty());
  for (const auto& path : periodic)
    EXPECT_EQ(path.find("checkpoint-000000002000.pb"), std::string::npos) << path << " is at the run's last step";
  const int writes = static_cast<int>(periodic.size()) + 1;
  EXPECT_GE(t.reporter.states["checkpointing"], writes)
      << "checkpointing heartbeats (" << periodic.size() << " periodic checkpoints and the final one)";
  EXPECT_GE(t.reporter.from_other_threads["checkpointing"], writes)
      << "checkpointing heartbeats sent while the service thread wrote the checkpoint";
  EXPECT_EQ(t.reporter.from_other_threads["training"] + t.reporter.from_other_threads["warmup"], 0)
      << "other heartbeats come from the service thread";
  EXPECT_TRUE(std::filesystem::exists(dir + "/checkpoint.pb"));
}

// The final-policy marker lands after policy.pb and before checkpoint.pb (deploy/train.sh runs
// the final evaluation beside the checkpoint's write): with checkpoint.pb unwritable (a non-empty
// directory stands there) the write fails, and policy.pb and the marker naming its version and
// step are there already. A learner starting in the run directory removes the marker.
TEST(LearnerService, MarksTheFinalPolicyBeforeWritingItsCheckpoint) {
  ServiceUnderTest t("checkpoint-run", 2000);
  const std::string dir = test::scratch_directory("l2f-service-final-marker");
  set_up_periodic_checkpoints(t, dir);
  ASSERT_TRUE(t.run());
  std::filesystem::create_directories(dir + "/checkpoint.pb/occupied");
  EXPECT_ANY_THROW(t.service->write_final_files()) << "checkpoint.pb is a directory";
  const std::string marker = dir + "/" + LearnerService::kFinalPolicyMarker;
  ASSERT_TRUE(std::filesystem::exists(marker)) << "no marker although policy.pb was written";
  const auto snapshot = policy::load_snapshot(dir + "/policy.pb");
  EXPECT_EQ(snapshot.training_step(), 2000u);
  EXPECT_EQ(test::read_bytes(marker), "policy_version " + std::to_string(snapshot.policy_version()) +
                                          " training_step " + std::to_string(snapshot.training_step()) + "\n")
      << "the marker's text";
  LearnerService::remove_final_policy_marker(dir);
  EXPECT_FALSE(std::filesystem::exists(marker)) << "the marker after remove_final_policy_marker";
  EXPECT_NO_THROW(LearnerService::remove_final_policy_marker(dir)) << "removing an absent marker";
}

// The marker is only a head start for the final evaluation: when it cannot be written (a
// non-empty directory stands there), checkpoint.pb is written all the same.
TEST(LearnerService, AnUnwritableFinalPolicyMarkerDoesNotStopTheCheckpoint) {
  ServiceUnderTest t("checkpoint-run", 2000);
  const std::string dir = test::scratch_directory("l2f-service-marker-blocked");
  set_up_periodic_checkpoints(t, dir);
  ASSERT_TRUE(t.run());
  std::filesystem::create_directories(dir + "/" + LearnerService::kFinalPolicyMarker + "/occupied");
  EXPECT_NO_THROW(t.service->write_final_files());
  EXPECT_EQ(read_checkpoint(dir + "/checkpoint.pb", nullptr).service().inserted_steps(), 2000u)
      << "the final checkpoint";
}

// Periodic checkpoints are written by a thread of their own; one that fails (here: a file
// stands where their directory goes) is counted and logged, and training and the final files
// go on.
TEST(LearnerService, AFailedPeriodicCheckpointIsCountedAndTrainingGoesOn) {
  ServiceUnderTest t("checkpoint-run", 2000);
  const std::string dir = test::scratch_directory("l2f-service-failed-checkpoint");
  test::write_bytes(dir + "/checkpoints", "not a directory");
  set_up_periodic_checkpoints(t, dir);
  ASSERT_TRUE(t.run()) << "a failed periodic checkpoint stopped training";
  double failures = -1;
  for (const auto& [name, value] : t.reporter.last)
    if (name == "checkpoint_failures") failures = value;
  EXPECT_GE(failures, 1.0) << "checkpoint_failures metric";
  t.service->write_final_files();
  EXPECT_EQ(read_checkpoint(dir + "/checkpoint.pb", nullptr).service().inserted_steps(), 2000u)
      << "the final checkpoint";
}

// Policy-version reservations, each test in a run directory of its own.
class VersionReservation : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::string("/tmp/l2f-service-") + ::testing::UnitTest::GetInstance()->current_test_info()->name() + "-" +
           std::to_string(::getpid());
    std::filesystem::remove_all(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  // A service of run `run_id` whose run directory is dir_.
  LearnerService& start(const std::string& run_id) {
    run_ = std::make_unique<ServiceUnderTest>(run_id, 2000);
    run_->service->set_run_directory(dir_);
    return *run_->service;
  }
  // The learner started again from `checkpoint` in dir_ (throws what resuming throws).
  std::unique_ptr<LearnerService> restart(const std::string& checkpoint) {
    auto resumed = LearnerService::resume(checkpoint, 0, source_, publisher_, run_->reporter);
    resumed->set_run_directory(dir_);
    return resumed;
  }
  std::string dir_;
  std::unique_ptr<ServiceUnderTest> run_;
  FakeSource source_;
  FakePublisher publisher_;
};

// A learner that dies between checkpoints has published versions its last checkpoint does not
// know; the resumed one must still publish above them (consumers reject versions that go back).
TEST_F(VersionReservation, VersionsNeverGoBackAfterACrashBetweenCheckpoints) {
  auto& service = start("crash-run");
  service.publish_policy();
  service.publish_policy();
  std::filesystem::create_directories(dir_ + "/checkpoints");
  const std::string checkpoint = dir_ + "/checkpoints/checkpoint-000000000002.pb";
  service.write_checkpoint(checkpoint);  // knows versions up to 2
  for (int i = 0; i < 3; ++i) service.publish_policy();
  const std::uint64_t last_published = run_->publisher.published.back().policy_version();
  ASSERT_EQ(last_published, 5u);
  // The process dies here: no final files.
  const std::uint64_t next = restart(checkpoint)->publish_policy().policy_version();
  EXPECT_GT(next, last_published) << "first version after the restart, last one published before the crash";
}

TEST_F(VersionReservation, CleanResumeContinuesRightAboveTheFinalVersion) {
  auto& service = start("final-run");
  for (int i = 0; i < 3; ++i) service.publish_policy();
  service.write_final_files();  // publishes version 4, then policy.pb and checkpoint.pb
  ASSERT_EQ(service.policy_version(), 4u);
  EXPECT_EQ(restart(dir_ + "/checkpoint.pb")->publish_policy().policy_version(), 5u)
      << "no block of versions skipped after a clean stop";
}

TEST_F(VersionReservation, ReservationOfAnotherRunIsIgnored) {
  start("this-run").write_final_files();  // version 1
  write_policy_version_reservation(dir_, "another-run", 5000);
  EXPECT_EQ(restart(dir_ + "/checkpoint.pb")->publish_policy().policy_version(), 2u);
}

TEST_F(VersionReservation, DamagedReservationIsAClearError) {
  start("damaged-run").write_final_files();
  std::ofstream(policy_version_reservation_path(dir_)) << "damaged-run 12x\n";
  try {
    restart(dir_ + "/checkpoint.pb");
    FAIL() << "a damaged reservation file was accepted";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("policy_version.reserved"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace l2f::learner
