// The follower on the policy topic (l2f/follower/dds_follower.hpp), in process on DDS domain
// 160 (its own): a late follower gets the learner's current policy at once (transient local);
// an adversarial publisher's bad samples are rejected by reason while the follower keeps its
// policy; the follower's heartbeat reaches l2f-monitor's table with role "follower".
#include <gtest/gtest.h>

#include <thread>

#include "l2f/follower/dds_follower.hpp"
#include "l2f/learner/dds_learner.hpp"
#include "l2f/monitor/dds_feed.hpp"
#include "l2f/monitor/table.hpp"
#include "support.hpp"

namespace l2f::follower {
namespace {

constexpr std::uint32_t kDomain = 160;
using namespace std::chrono_literals;

// Polls until `done` or 10 s pass.
template <typename Done>
bool poll_until(DdsPolicyFollower& receiver, Done done) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < deadline) {
    receiver.poll();
    if (done()) return true;
    receiver.wait(50ms);
  }
  return false;
}

TEST(DdsFollower, LateJoinerGetsThePolicyAndAdversarialSamplesAreRejectedByReason) {
  dds::Participant learner_participant(kDomain);
  learner::DdsPolicyPublisher learner(learner_participant);
  learner.publish(testing::paper_snapshot(1, 7, "run-a"));

  // The follower starts after the policy was published.
  dds::Participant participant(kDomain);
  FollowerOptions options;
  options.pinned_run = "run-a";
  Follower follower(options);
  DdsPolicyFollower receiver(participant, follower, "0");
  ASSERT_TRUE(poll_until(receiver, [&] { return follower.flying(); })) << "no policy reached the late follower";
  EXPECT_EQ(follower.flying_version(), 7u);
  MotorCommands flying;
  StateEstimate state;
  state.position_m = {0.1f, 0.f, -0.1f};
  ASSERT_TRUE(follower.act(state, Reference{}, flying));

  // The adversary: its own participant on the same domain and topic.
  dds::Participant adversary_participant(kDomain);
  learner::DdsPolicyPublisher adversary(adversary_participant);
  auto expect_rejected = [&](const policy::PolicySnapshot& bad, const std::string& reason) {
    const auto before = receiver.rejections()[reason];
    adversary.publish(bad);
    ASSERT_TRUE(poll_until(receiver, [&] { return receiver.rejections()[reason] > before; }))
        << "no '" << reason << "' rejection counted (rejected " << receiver.rejected() << " in all)";
    EXPECT_EQ(follower.flying_version(), 7u) << "flying version after a '" << reason << "' sample";
    follower.reset_history();
    MotorCommands now;
    ASSERT_TRUE(follower.act(state, Reference{}, now));
    follower.reset_history();
    EXPECT_EQ(now.action, flying.action) << "the commands changed after a '" << reason << "' sample";
  };
  auto tampered = testing::paper_snapshot(2, 8, "run-a");
  tampered.mutable_layers(0)->set_weights(5, tampered.layers(0).weights(5) + 0.25f);
  expect_rejected(tampered, reason::kChecksum);
  expect_rejected(testing::paper_snapshot(2, 9, "run-evil"), reason::kRun);
  expect_rejected(testing::paper_snapshot(2, 6, "run-a"), reason::kVersion);
  auto wrong_vector = testing::paper_snapshot(2, 10, "run-a");
  wrong_vector.set_test_action(0, wrong_vector.test_action(0) + 0.01f);
  expect_rejected(wrong_vector, reason::kTestVector);
  nn::Mlp<float> wide(146, {{64, nn::Activation::kTanh}, {4, nn::Activation::kIdentity}});
  Rng rng(3);
  wide.initialize(rng);
  policy::SnapshotInfo info;
  info.run_id = "run-a";
  info.policy_version = 11;
  expect_rejected(policy::build_snapshot(wide, info), reason::kArchitecture);
  EXPECT_EQ(receiver.rejected(), 5u);

  // The learner's next version still swaps in.
  learner.publish(testing::paper_snapshot(3, 12, "run-a"));
  ASSERT_TRUE(poll_until(receiver, [&] { return follower.flying_version() == 12u; }));

  // Its heartbeat, as l2f-monitor sees it.
  const auto feed = monitor::open_dds_feed(kDomain);
  monitor::ProcessTable table;
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  std::string rendered;
  while (std::chrono::steady_clock::now() < deadline) {
    receiver.report(true);
    monitor::FeedSamples samples;
    feed->take(samples);
    for (const auto& h : samples.heartbeats) table.on_heartbeat(h, idl::wall_time_s());
    for (const auto& m : samples.metrics) table.on_metrics(m, idl::wall_time_s());
    rendered = table.render(idl::wall_time_s());
    if (rendered.find("follower") != std::string::npos && rendered.find("flying run run-a") != std::string::npos)
      break;
    feed->wait(100ms);
  }
  EXPECT_NE(rendered.find("follower"), std::string::npos) << "the monitor's table:\n" << rendered;
  EXPECT_NE(rendered.find("flying run run-a"), std::string::npos) << "the monitor's table:\n" << rendered;
  EXPECT_NE(rendered.find(" 12 "), std::string::npos) << "policy version 12 in the monitor's table:\n" << rendered;
}

}  // namespace
}  // namespace l2f::follower
