// Which snapshots a follower takes: the rogue policy (the run's id, a version far above
// the learner's) neither flies nor locks the learner's later policies out; training steps never
// go backwards per learner; a restarted learner is followed.
#include "l2f/actor/policy_filter.hpp"

#include <gtest/gtest.h>

namespace l2f::actor {
namespace {

policy::PolicySnapshot snapshot(const std::string& run, std::uint64_t version, std::uint64_t step) {
  policy::PolicySnapshot s;
  s.set_run_id(run);
  s.set_policy_version(version);
  s.set_training_step(step);
  return s;
}

std::string reason_of(const RejectionOr& r) { return r ? r->reason : ""; }

TEST(PolicyFilter, RoguePolicyOfTheRunNeitherFliesNorLocksTheLearnerOut) {
  PolicyFilter f;
  f.pin_run("run-a");
  EXPECT_FALSE(f.set_learner("learner-guid"));
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 1, 0), "learner-guid")), "");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 1'000'000'000, 9'000'000), "rogue-guid")), "not_from_learner");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 2, 100), "learner-guid")), "") << "the learner's next version";
  EXPECT_EQ(f.current_version(), 2u);
  EXPECT_EQ(reason_of(f.admit(snapshot("run-b", 3, 200), "learner-guid")), "foreign_run");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 2, 200), "learner-guid")), "stale_version");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 3, 50), "learner-guid")), "training_step_backwards");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 3, 100), "learner-guid")), "") << "same step, higher version";
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 4, 120), "")), "not_from_learner") << "unknown writer";
}

TEST(PolicyFilter, RestartedLearnerIsFollowedAndItsEarlySnapshotTaken) {
  PolicyFilter f;
  f.pin_run("run-a");
  f.set_learner("old-learner");
  ASSERT_FALSE(f.admit(snapshot("run-a", 10, 5000), "old-learner"));
  // The resumed learner publishes from a new participant, at an earlier training step, before
  // its run configuration arrived: refused at first, taken once it is known as the learner.
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 1001, 4000), "new-learner")), "not_from_learner");
  const auto pending = f.set_learner("new-learner");
  ASSERT_TRUE(pending);
  EXPECT_EQ(pending->policy_version(), 1001u);
  EXPECT_EQ(f.current_version(), 1001u);
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 1002, 4100), "new-learner")), "");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 11, 6000), "old-learner")), "not_from_learner");
}

TEST(PolicyFilter, WithoutAKnownLearnerVersionsAndStepsRiseAndResetRecovers) {
  PolicyFilter f;
  f.pin_run("run-a");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 5, 100), "w1")), "");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 5, 100), "w2")), "stale_version");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 6, 99), "w2")), "training_step_backwards");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 1'000'000, 200), "w2")), "");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 7, 300), "w1")), "stale_version") << "locked out without a learner";
  f.reset();
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 7, 300), "w1")), "") << "an operator reset recovers";
  // Once the learner is known, the stranger's huge version does not matter.
  f.set_learner("w1");
  EXPECT_EQ(reason_of(f.admit(snapshot("run-a", 8, 400), "w1")), "");
}

}  // namespace
}  // namespace l2f::actor
