// The follower on the policy topic (l2f/follower/dds_follower.hpp), on DDS domains 160 (in
// process) and 161 (the l2f-policy-follower program), their own: a late follower gets the
// learner's current policy at once (transient local); an adversarial publisher's bad samples are
// rejected by reason while the follower keeps its policy; the follower's heartbeat reaches
// l2f-monitor's table with role "follower".
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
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

// The learner's two policies of one version, as LearnerService publishes them: the deployed one
// (weights from `seed`), which followers fly, and a behaviour policy with other weights.
void publish_both(learner::DdsPolicyPublisher& learner, std::uint64_t seed, std::uint64_t version,
                  const std::string& run) {
  const auto deployed = testing::paper_snapshot(seed, version, run);
  learner.publish(&deployed, testing::paper_snapshot(seed + 1000, version, run));
}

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
  publish_both(learner, 1, 7, "run-a");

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
    adversary.publish(&bad, bad);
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
  publish_both(learner, 3, 12, "run-a");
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
  std::printf("the monitor's table:\n%s", rendered.c_str());
  EXPECT_NE(rendered.find("follower"), std::string::npos) << "the monitor's table:\n" << rendered;
  EXPECT_NE(rendered.find("flying run run-a"), std::string::npos) << "the monitor's table:\n" << rendered;
  EXPECT_NE(rendered.find(" 12 "), std::string::npos) << "policy version 12 in the monitor's table:\n" << rendered;
}

}  // namespace
}  // namespace l2f::follower

namespace l2f::follower {
namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The program itself on domain 161: a policy published before and after it starts reaches it,
// it flies them, and l2f-monitor --once lists it with role follower and the version it flies.
TEST(DdsFollowerProcess, FliesThePublishedPolicyAndShowsInTheMonitor) {
  const std::string bin = L2F_BIN_DIR;
  const std::string log = "/tmp/l2f-follower-process-test-" + std::to_string(::getpid());
  dds::Participant learner_participant(161);
  learner::DdsPolicyPublisher learner(learner_participant);
  publish_both(learner, 1, 3, "run-p");
  const std::string follower_command = bin + "/l2f-policy-follower --domain-id 161 --duration-s 6 --print-interval-s 0.5 --pin-run run-p > " +
                                       log + ".follower 2>&1 &";
  ASSERT_EQ(std::system(follower_command.c_str()), 0);
  std::this_thread::sleep_for(1500ms);
  publish_both(learner, 2, 4, "run-p");
  const std::string monitor_command =
      bin + "/l2f-monitor --domain-id 161 --once --once-wait-s 2 > " + log + ".monitor 2>&1";
  EXPECT_EQ(std::system(monitor_command.c_str()), 0) << read_text(log + ".monitor");
  // The follower exits by itself after its 6 simulated (real-time) seconds.
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  std::string out;
  while (std::chrono::steady_clock::now() < deadline) {
    out = read_text(log + ".follower");
    if (out.find("flew ") != std::string::npos) break;
    std::this_thread::sleep_for(200ms);
  }
  const std::string table = read_text(log + ".monitor");
  std::printf("l2f-monitor --once:\n%s", table.c_str());
  EXPECT_NE(out.find("flying policy version 3 of run run-p"), std::string::npos) << out;
  EXPECT_NE(out.find("flying policy version 4 of run run-p"), std::string::npos) << out;
  EXPECT_NE(out.find("final policy version 4"), std::string::npos) << out;
  EXPECT_NE(table.find("follower"), std::string::npos) << table;
  EXPECT_NE(table.find("flying run run-p"), std::string::npos) << table;
  std::remove((log + ".follower").c_str());
  std::remove((log + ".monitor").c_str());
}

}  // namespace
}  // namespace l2f::follower
