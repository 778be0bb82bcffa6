// The follower's gates (l2f/follower/follower.hpp): each bad policy is rejected with its reason
// and counted, and the policy flying keeps flying; the checksum is policy.proto's.
#include <gtest/gtest.h>

#include "l2f/follower/follower.hpp"
#include "support.hpp"

namespace l2f::follower {
namespace {

using testing::paper_policy;
using testing::paper_snapshot;
using testing::resealed;

TEST(FollowerChecksum, AgreesWithThePolicyLibraryOnRealSnapshots) {
  for (std::uint64_t seed : {1, 2, 3}) {
    const auto snapshot = paper_snapshot(seed);
    const PolicyDescription p = from_snapshot(snapshot);
    EXPECT_EQ(compute_checksum(p), policy::compute_checksum(snapshot)) << "seed " << seed;
    EXPECT_EQ(compute_checksum(p), snapshot.checksum_crc32()) << "seed " << seed << ": stored checksum";
  }
  // Another architecture and activation (fast tanh hidden layers): the header bytes count too.
  const auto fast = paper_snapshot(4, 1, "run-a", nn::Activation::kFastTanh);
  EXPECT_EQ(compute_checksum(from_snapshot(fast)), policy::compute_checksum(fast));
  // The zlib check value of "123456789".
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32("123456789", 9), policy::crc32("123456789", 9));
}

TEST(FollowerChecksum, ChangesWithOneWeightBit) {
  PolicyDescription p = paper_policy(1);
  const std::uint32_t before = compute_checksum(p);
  p.layers[1].weights[17] = std::nextafter(p.layers[1].weights[17], 1.f);
  EXPECT_NE(compute_checksum(p), before);
}

TEST(FollowerInference, ReproducesTheEmbeddedTestVector) {
  const auto snapshot = paper_snapshot(5);
  const PolicyDescription p = from_snapshot(snapshot);
  const CompiledPolicy compiled(p);
  std::array<float, 4> action{};
  CompiledPolicy::Workspace ws;
  compiled.forward(p.test_observation.data(), action.data(), ws);
  for (int i = 0; i < 4; ++i)
    EXPECT_NEAR(action[static_cast<std::size_t>(i)], snapshot.test_action(i), 1e-5) << "motor " << i;
  // And on other inputs, the PolicyRunner of the actors.
  policy::PolicyRunner runner(snapshot);
  Rng rng(9);
  for (int k = 0; k < 20; ++k) {
    std::vector<float> obs(146);
    for (auto& v : obs) v = static_cast<float>(rng.uniform(-1, 1));
    std::array<float, 4> expected{};
    runner.act(obs.data(), expected.data());
    compiled.forward(obs.data(), action.data(), ws);
    for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(action[i], expected[i], 1e-5) << "input " << k << " motor " << i;
  }
}

// A follower flying version 5 of run-a.
class Gates : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(follower.offer(paper_policy(1, 5))) << "the good policy must pass";
    ASSERT_EQ(follower.flying_version(), 5u);
    act(flying_action);
  }
  void act(MotorCommands& out) {
    follower.reset_history();
    StateEstimate s;
    s.position_m = {0.1f, -0.2f, 0.05f};
    ASSERT_TRUE(follower.act(s, Reference{}, out));
  }
  void expect_rejected(const PolicyDescription& p, const std::string& reason) {
    const auto before = follower.rejections()[reason];
    const auto rejection = follower.offer(p);
    ASSERT_TRUE(rejection) << "expected a rejection for " << reason;
    EXPECT_EQ(rejection->reason, reason) << rejection->detail;
    EXPECT_EQ(follower.rejections()[reason], before + 1) << reason << " count";
    EXPECT_EQ(follower.flying_version(), 5u) << "flying version after the " << reason << " rejection";
    EXPECT_EQ(follower.flying_run(), "run-a");
    MotorCommands now;
    act(now);
    for (std::size_t i = 0; i < 4; ++i)
      EXPECT_EQ(now.action[i], flying_action.action[i]) << "motor " << i << " after the " << reason << " rejection";
  }
  Follower follower;
  MotorCommands flying_action;
};

TEST_F(Gates, WrongChecksum) {
  PolicyDescription p = paper_policy(2, 6);
  p.checksum_crc32 ^= 0x10u;
  expect_rejected(p, reason::kChecksum);
  // A changed weight under the old checksum is caught too.
  p = paper_policy(2, 6);
  p.layers[0].weights[3] += 0.5f;
  expect_rejected(p, reason::kChecksum);
}

TEST_F(Gates, UnsupportedArchitecture) {
  PolicyDescription p = paper_policy(2, 6);
  p.layers.back().activation = kActivationIdentity;  // unbounded output
  expect_rejected(resealed(p), reason::kArchitecture);
  p = paper_policy(2, 6);
  p.layers[0].activation = 7;  // unknown hidden activation
  expect_rejected(resealed(p), reason::kArchitecture);
  // Five outputs (the layer and its biases grown consistently).
  p = paper_policy(2, 6);
  auto& last = p.layers.back();
  last.output_size = 5;
  last.weights.resize(5 * last.input_size, 0.01f);
  last.biases.resize(5, 0.f);
  p.test_action.resize(5, 0.f);
  p.action_size = 5;
  expect_rejected(resealed(p), reason::kArchitecture);
}

TEST_F(Gates, UnsupportedLayoutAndFormat) {
  PolicyDescription p = paper_policy(2, 6);
  p.observation_layout = "l2f.actor.something_else.v1";
  expect_rejected(p, reason::kObservationLayout);
  p = paper_policy(2, 6);
  p.format_version = 2;
  expect_rejected(p, reason::kFormatVersion);
  p = paper_policy(2, 6);
  p.action_history_rate_hz = 50;
  expect_rejected(p, reason::kActionHistoryRate);
  p = paper_policy(2, 6);
  p.layers[1].biases.pop_back();
  expect_rejected(p, reason::kMalformed);
}

TEST_F(Gates, FailingTestVector) {
  PolicyDescription p = paper_policy(2, 6);
  p.test_action[2] += 2e-5f;  // beyond the 1e-5 tolerance; the checksum does not cover the test vector
  expect_rejected(p, reason::kTestVector);
  // Within the tolerance it passes.
  p = paper_policy(2, 6);
  p.test_action[2] += 5e-6f;
  EXPECT_FALSE(follower.offer(p));
  EXPECT_EQ(follower.flying_version(), 6u);
}

TEST_F(Gates, AnotherRun) {
  expect_rejected(paper_policy(2, 6, "run-b"), reason::kRun);
  // Pinned to run-c, run-a's newer versions are refused as well.
  follower.pin_run("run-c");
  expect_rejected(paper_policy(2, 7, "run-a"), reason::kRun);
}

TEST_F(Gates, OlderOrSameVersion) {
  expect_rejected(paper_policy(2, 4), reason::kVersion);
  expect_rejected(paper_policy(2, 5), reason::kVersion);
  EXPECT_FALSE(follower.offer(paper_policy(2, 6))) << "a newer version of the same run swaps in";
  EXPECT_EQ(follower.flying_version(), 6u);
  EXPECT_EQ(follower.accepted(), 2u);
}

TEST(FollowerPins, PinnedVersionFliesAndNothingSwapsAfter) {
  FollowerOptions options;
  options.pinned_run = "run-a";
  options.pinned_version = 3;
  Follower follower(options);
  ASSERT_TRUE(follower.offer(paper_policy(1, 2)));
  EXPECT_EQ(follower.rejections()[reason::kPinnedVersion], 1u);
  EXPECT_FALSE(follower.flying());
  MotorCommands out;
  EXPECT_FALSE(follower.act(StateEstimate{}, Reference{}, out)) << "act without a policy";
  EXPECT_FALSE(follower.offer(paper_policy(1, 3)));
  EXPECT_EQ(follower.flying_version(), 3u);
  const auto later = follower.offer(paper_policy(1, 4));
  ASSERT_TRUE(later);
  EXPECT_EQ(later->reason, reason::kPinnedVersion);
  EXPECT_EQ(follower.flying_version(), 3u);
  EXPECT_EQ(follower.rejected(), 2u);
}

TEST(FollowerPwm, RoundsAndClamps) {
  EXPECT_EQ(to_pwm(-1.f), 0);
  EXPECT_EQ(to_pwm(1.f), 65535);
  EXPECT_EQ(to_pwm(0.f), 32768);  // 32767.5 rounds up
  EXPECT_EQ(to_pwm(-2.f), 0);
  EXPECT_EQ(to_pwm(3.f), 65535);
  EXPECT_EQ(to_pwm(0.5f), 49151);  // 49151.25
}

}  // namespace
}  // namespace l2f::follower
