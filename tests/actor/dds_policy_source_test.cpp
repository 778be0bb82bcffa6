// DdsPolicySource, the one policy reader of the actors and the live evaluator, on a real DDS
// domain: the learner of the run it follows publishes good and bad snapshots, a stranger
// publishes the run's policy with a version far ahead. Every bad one is refused under its reason
// (a wire check, the observation size, the checksum, a foreign run, an old version, training
// steps going back, a writer that is not the learner) and counted; none is handed out, and the
// learner's next policy still is. And each reader gets the policy of its stream from the
// learner's publisher: the actors' the behaviour policy, the evaluator's the deployed one.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <optional>
#include <string>

#include "../support/dds_policy_writer.hpp"
#include "../support/test_policy.hpp"
#include "l2f/actor/dds_adapters.hpp"
#include "l2f/config.hpp"
#include "l2f/learner/dds_learner.hpp"

namespace l2f {
namespace {

using namespace std::chrono_literals;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 131;
// The final-policy test's: a domain of its own too.
constexpr int kFinalPolicyDomain = 189;
// The test of a learner gone before its first policy is taken: its own domain too.
constexpr int kGoneBeforeFirstTakeDomain = 191;

// The run configuration `participant` receives within 20 s, as an actor waits for it.
auto run_configuration_within_20s(const dds::Participant& participant) {
  std::atomic<bool> stop{false};
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  return actor::wait_for_run_configuration(participant, stop, [&] {
    if (std::chrono::steady_clock::now() > deadline) stop = true;
  });
}

TEST(DdsPolicySource, RefusesEachBadSnapshotByReasonAndStillTakesTheLearners) {
  const auto config = config::load_file(std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto");
  const int observation_size = environment_parameters<float>(config.environment()).actor_observation_size();
  const dds::Participant learner(kDomain), stranger(kDomain), follower(kDomain);
  const learner::RunConfigPublisher run_config(learner, "run-a", config);
  test::DdsPolicyWriter learner_policies(learner, idl::PolicyStream::kBehaviour),
      stranger_policies(stranger, idl::PolicyStream::kBehaviour);

  const auto run = run_configuration_within_20s(follower);
  ASSERT_TRUE(run) << "no run configuration within 20 s";
  actor::DdsPolicySource source(follower, observation_size, idl::PolicyStream::kBehaviour);
  source.follow_run(*run);
  ASSERT_TRUE(learner_policies.wait_for_readers(1, 20s));
  ASSERT_TRUE(stranger_policies.wait_for_readers(1, 20s));

  // The topic keeps one sample: each is sent after the previous one was judged.
  auto until = [&](const std::function<bool()>& done) {
    const auto limit = std::chrono::steady_clock::now() + 20s;
    while (!done() && std::chrono::steady_clock::now() < limit) {
      (void)source.latest();
      source.wait(50ms);
    }
    return done();
  };
  std::map<std::string, std::uint64_t> expected;
  auto refused = [&](const std::string& reason, test::DdsPolicyWriter& writer, const policy::PolicySnapshot& snapshot,
                     const std::function<void(l2f_msg_dds__PolicySnapshot_&)>& corrupt = {}) {
    ++expected[reason];
    writer.publish(snapshot, corrupt);
    EXPECT_TRUE(until([&] { return source.rejections() == expected; }))
        << reason << ": rejections " << ::testing::PrintToString(source.rejections());
  };

  learner_policies.publish(test::small_snapshot(config, "run-a", 1, 100));
  ASSERT_TRUE(until([&] { return source.accepted() == 1; })) << ::testing::PrintToString(source.rejections());
  ASSERT_EQ(source.latest_snapshot()->policy_version(), 1u);

  refused("weights_size", learner_policies, test::small_snapshot(config, "run-a", 2, 200),
          [](l2f_msg_dds__PolicySnapshot_& wire) { wire.weights._length -= 1; });
  refused("observation_size", learner_policies, test::small_snapshot(config, "run-a", 2, 200, observation_size + 4));
  auto tampered = test::small_snapshot(config, "run-a", 2, 200);
  tampered.mutable_layers(0)->set_weights(0, tampered.layers(0).weights(0) + 0.5f);
  refused("verification", learner_policies, tampered);
  refused("foreign_run", learner_policies, test::small_snapshot(config, "run-b", 2, 200));
  refused("stale_version", learner_policies, test::small_snapshot(config, "run-a", 1, 200));
  refused("training_step_backwards", learner_policies, test::small_snapshot(config, "run-a", 2, 50));
  refused("not_from_learner", stranger_policies, test::small_snapshot(config, "run-a", 1'000'000'000, 5'000'000));

  EXPECT_EQ(source.rejected(), 7u);
  EXPECT_EQ(source.accepted(), 1u);
  EXPECT_EQ(source.latest_snapshot()->policy_version(), 1u) << "a refused snapshot was handed out";

  learner_policies.publish(test::small_snapshot(config, "run-a", 2, 200));
  EXPECT_TRUE(until([&] { return source.accepted() == 2; })) << ::testing::PrintToString(source.rejections());
  EXPECT_EQ(source.latest_snapshot()->policy_version(), 2u) << "the learner was locked out";
  EXPECT_EQ(source.latest()->version, 2u);
  EXPECT_EQ(source.rejected(), 7u);
}

TEST(DdsPolicySource, TheActorsGetTheBehaviourPolicyAndTheEvaluatorTheDeployedOne) {
  const auto config = config::load_file(std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto");
  const int observation_size = environment_parameters<float>(config.environment()).actor_observation_size();
  const dds::Participant learner(kDomain), actor_participant(kDomain), evaluator_participant(kDomain);
  const learner::RunConfigPublisher run_config(learner, "run-s", config);
  learner::DdsPolicyPublisher publisher(learner);
  const auto run = run_configuration_within_20s(actor_participant);
  ASSERT_TRUE(run) << "no run configuration within 20 s";
  actor::DdsPolicySource actors(actor_participant, observation_size, idl::PolicyStream::kBehaviour);
  actor::DdsPolicySource evaluator(evaluator_participant, observation_size, idl::PolicyStream::kDeployed);
  actors.follow_run(*run);
  evaluator.follow_run(*run);

  // One version, two networks (weights from seeds 3 and 4), as LearnerService::publish_policy.
  const auto deployed = test::small_snapshot(config, "run-s", 1, 100, 0, 3);
  const auto behaviour = test::small_snapshot(config, "run-s", 1, 100, 0, 4);
  ASSERT_NE(deployed.layers(0).weights(0), behaviour.layers(0).weights(0));
  publisher.publish(&deployed, behaviour);
  const auto limit = std::chrono::steady_clock::now() + 20s;
  while ((actors.accepted() == 0 || evaluator.accepted() == 0) && std::chrono::steady_clock::now() < limit) {
    (void)actors.latest();
    (void)evaluator.latest();
    actors.wait(50ms);
  }
  ASSERT_EQ(actors.accepted(), 1u) << ::testing::PrintToString(actors.rejections());
  ASSERT_EQ(evaluator.accepted(), 1u) << ::testing::PrintToString(evaluator.rejections());
  EXPECT_EQ(actors.latest_snapshot()->layers(0).weights(0), behaviour.layers(0).weights(0))
      << "the actors' reader took the deployed policy";
  EXPECT_EQ(evaluator.latest_snapshot()->layers(0).weights(0), deployed.layers(0).weights(0))
      << "the evaluator's reader took the behaviour policy";
  EXPECT_EQ(actors.latest_snapshot()->policy_version(), evaluator.latest_snapshot()->policy_version());
}

// A learner of run `run_id` on `domain` publishes policy versions 1 .. `versions`; the follower's
// deployed-stream reader takes the first `taken_before_leaving` of them while the learner is
// there, then the learner waits until the rest is acknowledged and leaves, and the reader takes
// it only then. Every version must be taken as the learner's, the last one flown.
void expect_every_version_of_a_learner_that_left(int domain, const std::string& run_id, std::uint64_t versions,
                                                 std::uint64_t taken_before_leaving) {
  const auto config = config::load_file(std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto");
  const int observation_size = environment_parameters<float>(config.environment()).actor_observation_size();
  const dds::Participant follower(domain);
  std::optional<actor::DdsPolicySource> source;
  auto take_until = [&](std::uint64_t accepted) {
    const auto limit = std::chrono::steady_clock::now() + 20s;
    while (source->accepted() < accepted && source->rejected() == 0 && std::chrono::steady_clock::now() < limit) {
      (void)source->latest();
      source->wait(50ms);
    }
  };
  {
    const dds::Participant learner(domain);
    const learner::RunConfigPublisher run_config(learner, run_id, config);
    learner::DdsPolicyPublisher publisher(learner);
    const auto run = run_configuration_within_20s(follower);
    ASSERT_TRUE(run) << "no run configuration within 20 s";
    source.emplace(follower, observation_size, idl::PolicyStream::kDeployed);
    source->follow_run(*run);
    ASSERT_TRUE(publisher.wait_for_deployed_readers(1, 20s)) << "the follower's policy reader did not match";
    for (std::uint64_t version = 1; version <= versions; ++version) {
      const auto deployed = test::small_snapshot(config, run_id, version, 100 * version, 0, 3);
      publisher.publish(&deployed, test::small_snapshot(config, run_id, version, 100 * version, 0, 4));
      if (version > taken_before_leaving) continue;
      take_until(version);
      ASSERT_EQ(source->accepted(), version) << ::testing::PrintToString(source->rejections());
    }
    ASSERT_TRUE(publisher.flush(20s)) << "the policies were not acknowledged";
  }
  take_until(versions);
  EXPECT_EQ(source->accepted(), versions) << "policies taken; rejections "
                                          << ::testing::PrintToString(source->rejections());
  ASSERT_TRUE(source->latest_snapshot());
  EXPECT_EQ(source->latest_snapshot()->policy_version(), versions) << "the version flown after the learner left";
}

// The learner publishes its final policy, waits for the acknowledgements and leaves: a reader that
// takes the snapshot only then (a flight stack between two control ticks, an actor at the end of
// a run) must still see it as the learner's, although Cyclone DDS no longer knows its writer.
TEST(DdsPolicySource, TakesTheFinalPolicyOfALearnerThatHasLeft) {
  expect_every_version_of_a_learner_that_left(kFinalPolicyDomain, "run-f", 2, 1);
}

// A follower that first takes the learner's policy after the learner left (a late evaluator on
// a run whose learner wrote its final policy and exited): the learner is still known as the run's
// learner, by the writer GUIDs recorded when its writers matched, so its policy is taken, not
// refused as a stranger's.
TEST(DdsPolicySource, TakesAPolicyWhoseLearnerLeftBeforeTheFirstTake) {
  expect_every_version_of_a_learner_that_left(kGoneBeforeFirstTakeDomain, "run-g", 1, 0);
}

}  // namespace
}  // namespace l2f
