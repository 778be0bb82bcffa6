// The one update schedule: its counts against a loop that counts by hand, and the same step
// sequence through l2f-train's update path and through the learner service, which must owe and
// run the same updates at every step (and so end with the same networks).
#include "l2f/learner/update_schedule.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <deque>
#include <vector>

#include "l2f/actor/actor.hpp"
#include "l2f/config.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/service.hpp"
#include "l2f/learner/td3.hpp"

namespace l2f::learner {
namespace {

TEST(IntervalSchedule, DueEqualsCountingStepByStep) {
  for (const auto& [warmup, interval] : std::vector<std::pair<std::uint64_t, std::uint64_t>>{
           {15000, 10}, {30000, 20}, {0, 1}, {7, 3}, {0, 10}, {1, 4}, {5, 5}}) {
    const IntervalSchedule s(warmup, interval);
    std::uint64_t counted = 0;
    for (std::uint64_t inserted = 0; inserted < 40000; ++inserted) {
      // The step that completes `inserted` steps owes an update when the count is a multiple of
      // the interval at or past the warm-up (FACTS section 4).
      if (inserted >= std::max<std::uint64_t>(warmup, 1) && inserted % interval == 0) ++counted;
      ASSERT_EQ(s.due(inserted), counted) << "due(" << inserted << ") with warmup " << warmup << " interval "
                                          << interval;
    }
  }
  EXPECT_THROW(IntervalSchedule(0, 0), std::invalid_argument);
}

TEST(IntervalSchedule, StepsCoveringIsTheInverseOfDue) {
  for (const IntervalSchedule s : {IntervalSchedule(15000, 10), IntervalSchedule(0, 3), IntervalSchedule(7, 4)}) {
    EXPECT_EQ(s.steps_covering(0), 0u);
    for (std::uint64_t updates = 1; updates < 5000; ++updates) {
      const std::uint64_t n = s.steps_covering(updates);
      ASSERT_EQ(s.due(n), updates) << "steps_covering(" << updates << ") = " << n;
      ASSERT_LT(s.due(n - 1), updates) << "steps_covering(" << updates << ") = " << n << " is not the fewest";
    }
  }
}

TEST(UpdateSchedule, PaperRunOwes98501CriticAnd48501ActorUpdates) {
  const auto s = UpdateSchedule::from_config(config::Td3Config{});
  EXPECT_EQ(s.critic_updates_due(14'999), 0u);
  EXPECT_EQ(s.critic_updates_due(15'000), 1u) << "first critic update with the 15,000th step";
  EXPECT_EQ(s.critic_updates_due(15'009), 1u);
  EXPECT_EQ(s.critic_updates_due(15'010), 2u);
  EXPECT_EQ(s.actor_updates_due(29'999), 0u);
  EXPECT_EQ(s.actor_updates_due(30'000), 1u) << "first actor update with the 30,000th step";
  EXPECT_EQ(s.actor_updates_due(30'020), 2u);
  EXPECT_EQ(s.critic_updates_due(1'000'000), 98'501u) << "(1,000,000 - 15,000) / 10 + 1";
  EXPECT_EQ(s.actor_updates_due(1'000'000), 48'501u) << "(1,000,000 - 30,000) / 20 + 1";
  EXPECT_EQ(s.critic_update_step(0), 15'000u);
  EXPECT_EQ(s.actor_update_step(48'500), 1'000'000u);
  EXPECT_TRUE(s.caught_up(1'000'000, 98'501, 48'501));
  EXPECT_FALSE(s.caught_up(1'000'000, 98'501, 48'500));
  // Any split of the inserted steps into batches reaches the same totals (distributed learner).
  std::uint64_t done = 0;
  for (std::uint64_t n = 0; n <= 100'000; n += 64) done = s.critic_updates_due(n);
  EXPECT_EQ(done, s.critic_updates_due(99'968));
}

// A small run whose warm-ups and intervals are not multiples of each other.
config::RunConfig small_config() {
  auto c = config::parse_text(R"(
    td3 { actor { hidden_width: 8 } critic { hidden_width: 8 } batch_size: 16
          critic_warmup_steps: 70 actor_warmup_steps: 135 critic_update_interval_steps: 3
          actor_update_interval_steps: 7 replay_capacity: 5000 }
    service { policy_publish_interval_actor_updates: 5 checkpoint_interval_steps: 0 }
    total_steps: 900)");
  config::validate(c);
  return c;
}

struct Owed {
  std::uint64_t inserted, critic, actor;
  bool operator==(const Owed&) const = default;
};

// Hands the service one single-step batch per take and records, at each take, what the service
// had inserted and done: it takes data only once every update owed so far has run.
class OneStepSource final : public TransitionSource {
 public:
  OneStepSource(std::deque<IncomingBatch> batches, const LearnerService*& service)
      : batches_(std::move(batches)), service_(service) {}
  std::size_t take(std::vector<IncomingBatch>& out, std::size_t) override {
    out.clear();
    seen.push_back({service_->inserted_steps(), service_->td3().critic_updates(), service_->td3().actor_updates()});
    if (batches_.empty()) return 0;
    out.push_back(std::move(batches_.front()));
    batches_.pop_front();
    return 1;
  }
  void wait(std::chrono::milliseconds) override {}
  std::vector<Owed> seen;

 private:
  std::deque<IncomingBatch> batches_;
  const LearnerService*& service_;
};
class NoPublisher final : public PolicyPublisher {
 public:
  void publish(const policy::PolicySnapshot*, const policy::PolicySnapshot&) override {}
};
class NoReporter final : public LearnerReporter {
 public:
  void heartbeat(const std::string&, std::uint64_t, std::uint64_t) override {}
  void metrics(std::uint64_t, const std::vector<std::pair<std::string, double>>&) override {}
};

TEST(UpdateSchedule, TrainerAndServiceOweAndRunTheSameUpdatesAtEveryStep) {
  const auto config = small_config();
  const auto parameters = environment_parameters<float>(config.environment());
  // The step sequence: an actor flying a constant policy.
  actor::VectorAdder adder;
  actor::ActorOptions options;
  options.seed = 5;
  actor::QuadrotorActor actor(parameters, options, &adder);
  auto policy = std::make_shared<actor::VersionedPolicy>();
  policy->version = 1;
  policy->act = [](const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    actions.setConstant(4, obs.cols(), 0.1f);
  };
  actor.set_policy(policy);
  while (adder.steps.size() < config.total_steps()) actor.step();

  // l2f-train's path: each step into the buffer, then every update owed (Trainer::step).
  const std::uint64_t seed = 11;
  const auto schedule = UpdateSchedule::from_config(config.td3());
  ReplayBuffer replay(config.td3().replay_capacity(), parameters.action_history_length);
  Td3 trainer_td3(config.td3(), parameters.actor_observation_size(), layout::kCriticObservationSize, seed, 1);
  std::vector<Owed> trainer{{0, 0, 0}};
  for (std::uint64_t k = 0; k < adder.steps.size(); ++k) {
    ASSERT_TRUE(replay.add(adder.steps[k])) << "step " << k;
    run_all_owed_updates(trainer_td3, replay, schedule, k + 1);
    trainer.push_back({k + 1, trainer_td3.critic_updates(), trainer_td3.actor_updates()});
  }
  EXPECT_EQ(trainer.back().critic, schedule.critic_updates_due(config.total_steps()));
  EXPECT_EQ(trainer.back().actor, schedule.actor_updates_due(config.total_steps()));

  // l2f-learner's path: the same steps as single-step batches of one actor stream.
  LearnerOptions service_options;
  service_options.config = config;
  service_options.seed = seed;
  service_options.workers = 1;
  service_options.run_id = "schedule-run";
  std::deque<IncomingBatch> batches;
  for (std::uint64_t k = 0; k < adder.steps.size(); ++k) {
    IncomingBatch b;
    b.header.run_id = service_options.run_id;
    b.header.environment_hash = config::environment_hash(config.environment());
    b.header.policy_version = 1;
    b.header.batch_sequence_number = k;
    b.header.actor_incarnation = 1;
    b.steps = {adder.steps[k]};
    batches.push_back(std::move(b));
  }
  const LearnerService* service_view = nullptr;
  OneStepSource source(std::move(batches), service_view);
  NoPublisher publisher;
  NoReporter reporter;
  LearnerService service(service_options, source, publisher, reporter);
  service_view = &service;
  std::atomic<bool> stop{false};
  ASSERT_TRUE(service.run(stop));
  std::vector<Owed> learner = source.seen;
  learner.push_back({service.inserted_steps(), service.td3().critic_updates(), service.td3().actor_updates()});

  ASSERT_EQ(learner.size(), trainer.size()) << "one record per inserted step and the end, in both paths";
  for (std::size_t k = 0; k < trainer.size(); ++k) {
    ASSERT_EQ(learner[k].inserted, trainer[k].inserted) << "record " << k;
    ASSERT_EQ(learner[k].critic, trainer[k].critic) << "critic updates after " << trainer[k].inserted << " steps";
    ASSERT_EQ(learner[k].actor, trainer[k].actor) << "actor updates after " << trainer[k].inserted << " steps";
  }
  // The same updates in the same order on the same data: the same networks, bit for bit.
  EXPECT_TRUE(service.td3().actor().parameters() == trainer_td3.actor().parameters())
      << "actor parameters differ between the trainer's and the service's update paths";
  EXPECT_TRUE(service.td3().critic(0).parameters() == trainer_td3.critic(0).parameters())
      << "critic parameters differ between the trainer's and the service's update paths";
}

}  // namespace
}  // namespace l2f::learner
