// The sample-to-insert limiter bounds the ratio error with fast and slow producers (the schedule
// itself: update_schedule_test.cpp).
#include "l2f/learner/rate_limiter.hpp"

#include <gtest/gtest.h>

#include <cstdint>

namespace l2f::learner {
namespace {

// A producer inserting `burst` steps whenever allowed against a learner doing at most `work`
// updates per round; the ratio error stays bounded either way.
void simulate(std::uint64_t burst, std::uint64_t work) {
  const IntervalSchedule schedule(1000, 10);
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
  EXPECT_LE(worst_backlog * schedule.interval_steps(), max_error + burst + schedule.interval_steps())
      << "ratio error with burst " << burst << " and work " << work;
  const double ratio = static_cast<double>(done) / static_cast<double>(inserted - schedule.warmup_steps());
  EXPECT_NEAR(ratio, 0.1, 0.01) << "updates per inserted step after warm-up";
}

TEST(SampleToInsertLimiter, FastProducerIsHeldBack) { simulate(200, 1); }
TEST(SampleToInsertLimiter, SlowProducerMakesTheLearnerWait) { simulate(3, 100); }
TEST(SampleToInsertLimiter, BalancedProducer) { simulate(10, 1); }

TEST(SampleToInsertLimiter, InsertsFreelyDuringWarmup) {
  SampleToInsertLimiter limiter(IntervalSchedule(15000, 10), 100);
  EXPECT_TRUE(limiter.can_insert(14999, 0));
  EXPECT_FALSE(limiter.can_update(14999, 0)) << "the first update falls due with the 15,000th step";
  EXPECT_TRUE(limiter.can_update(15000, 0));
  EXPECT_FALSE(limiter.can_insert(15100, 0)) << "100 steps past the warm-up without an update";
}

}  // namespace
}  // namespace l2f::learner
