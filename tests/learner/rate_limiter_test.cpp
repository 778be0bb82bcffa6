// The update schedule equals the single-process loop, and the limiter bounds the ratio error
// with fast and slow producers.
#include "l2f/learner/rate_limiter.hpp"

#include <gtest/gtest.h>

#include <cstdint>

namespace l2f::learner {
namespace {

TEST(IntervalSchedule, DueEqualsCountingTheSingleProcessLoop) {
  for (const IntervalSchedule s : {IntervalSchedule{15000, 10}, IntervalSchedule{30000, 20}, IntervalSchedule{0, 1},
                                 IntervalSchedule{7, 3}, IntervalSchedule{0, 10}}) {
    std::uint64_t counted = 0;
    for (std::uint64_t step = 0; step < 40000; ++step) {
      ASSERT_EQ(s.due(step), counted) << "due(" << step << ") with warmup " << s.warmup_steps << " interval "
                                      << s.interval_steps;
      counted += s.triggers(step);
    }
  }
  // The paper's run: 100,000 critic and 50,000 actor updates minus the warm-up.
  EXPECT_EQ((IntervalSchedule{15000, 10}.due(1000000)), 98500u);
  EXPECT_EQ((IntervalSchedule{30000, 20}.due(1000000)), 48500u);
}

TEST(IntervalSchedule, StepsCoveringIsTheInverseOfDue) {
  const IntervalSchedule s{15000, 10};
  for (std::uint64_t updates = 1; updates < 5000; ++updates) {
    const std::uint64_t n = s.steps_covering(updates);
    ASSERT_EQ(s.due(n), updates) << "steps_covering(" << updates << ") = " << n;
    ASSERT_LT(s.due(n - 1), updates) << "steps_covering(" << updates << ") is not the fewest";
  }
}

// A producer inserting `burst` steps whenever allowed against a learner doing at most `work`
// updates per round; the ratio error stays bounded either way.
void simulate(std::uint64_t burst, std::uint64_t work) {
  const IntervalSchedule schedule{1000, 10};
  const std::uint64_t max_error = 500;
  SampleToInsertLimiter limiter(schedule, max_error);
  std::uint64_t inserted = 0, done = 0;
  std::uint64_t worst_backlog = 0;
  for (int round = 0; round < 100000 && inserted < 200000; ++round) {
    for (std::uint64_t k = 0; k < burst && limiter.can_insert(inserted, done); ++k) ++inserted;
    for (std::uint64_t k = 0; k < work && limiter.can_update(inserted, done); ++k) ++done;
    worst_backlog = std::max(worst_backlog, limiter.backlog(inserted, done));
    // The learner never runs ahead of the data.
    ASSERT_LE(done, schedule.due(inserted)) << "round " << round;
  }
  EXPECT_GT(inserted, 100000u) << "producer starved (burst " << burst << ", work " << work << ")";
  // Backlog in updates times the interval is the error in steps: bounded by max_error (+ one burst).
  EXPECT_LE(worst_backlog * schedule.interval_steps, max_error + burst + schedule.interval_steps)
      << "ratio error with burst " << burst << " and work " << work;
  const double ratio = static_cast<double>(done) / static_cast<double>(inserted - schedule.warmup_steps);
  EXPECT_NEAR(ratio, 0.1, 0.01) << "updates per inserted step after warm-up";
}

TEST(SampleToInsertLimiter, FastProducerIsHeldBack) { simulate(200, 1); }
TEST(SampleToInsertLimiter, SlowProducerMakesTheLearnerWait) { simulate(3, 100); }
TEST(SampleToInsertLimiter, BalancedProducer) { simulate(10, 1); }

TEST(SampleToInsertLimiter, InsertsFreelyDuringWarmup) {
  SampleToInsertLimiter limiter(IntervalSchedule{15000, 10}, 100);
  EXPECT_TRUE(limiter.can_insert(14999, 0));
  EXPECT_FALSE(limiter.can_update(15000, 0)) << "the first update falls due with step index 15000";
  EXPECT_TRUE(limiter.can_update(15001, 0));
  EXPECT_FALSE(limiter.can_insert(15100, 0)) << "100 steps past the warm-up without an update";
}

}  // namespace
}  // namespace l2f::learner
