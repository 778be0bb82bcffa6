// The learner service with in-process fakes of its transport: validation of incoming batches,
// the update ratio, the policy cadence, and an exact resume of its counters.
#include "l2f/learner/service.hpp"

#include <gtest/gtest.h>

#include <deque>
#include <filesystem>
#include <fstream>

#include "l2f/actor/actor.hpp"
#include "l2f/config.hpp"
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
    out.clear();
    while (!queue.empty() && out.size() < max_batches) {
      out.push_back(std::move(queue.front()));
      queue.pop_front();
    }
    return out.size();
  }
  void wait(std::chrono::milliseconds) override { ++waits; }
  int waits = 0;
};
class FakePublisher final : public PolicyPublisher {
 public:
  std::vector<policy::PolicySnapshot> published;
  void publish(const policy::PolicySnapshot& s) override { published.push_back(s); }
};
class FakeReporter final : public LearnerReporter {
 public:
  void heartbeat(const std::string&, std::uint64_t, std::uint64_t) override {}
  void metrics(std::uint64_t, const std::vector<std::pair<std::string, double>>& v) override { last = v; }
  std::vector<std::pair<std::string, double>> last;
};

// Steps from a real actor with a constant policy, cut into batches of `steps_per_batch`.
std::vector<IncomingBatch> actor_batches(const std::string& run_id, std::uint64_t hash, std::uint32_t actor_id,
                                         int steps, std::size_t steps_per_batch) {
  actor::VectorAdder adder;
  actor::ActorOptions options;
  options.actor_id = actor_id;
  options.seed = actor_id;
  actor::QuadrotorActor a(environment_parameters<float>(config::EnvironmentConfig{}), options, adder);
  auto p = std::make_shared<actor::VersionedPolicy>();
  p->version = 1;
  p->act = [](const Eigen::MatrixXf&, Eigen::MatrixXf& actions) { actions.setConstant(0.33f); };
  a.set_policy(p);
  for (int t = 0; t < steps; ++t) a.step();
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
  explicit ServiceUnderTest(const std::string& run_id, std::uint64_t total_steps = 0) {
    LearnerOptions options;
    options.config = small_config();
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
idl::TransitionBatchHeader header_of_actor_3() {
  idl::TransitionBatchHeader h;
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
  ASSERT_GE(publisher.published.size(), 2u);
  for (std::size_t i = 1; i < publisher.published.size(); ++i)
    EXPECT_EQ(publisher.published[i].policy_version(), publisher.published[i - 1].policy_version() + 1);
  // One snapshot at the start, then one every 10 actor updates.
  EXPECT_EQ(publisher.published.size(), 1 + service.td3().actor_updates() / 10);
  EXPECT_NO_THROW(policy::verify_snapshot(publisher.published.back()));
  EXPECT_EQ(publisher.published.back().run_id(), "test-run");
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
  std::filesystem::remove_all(dir);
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
