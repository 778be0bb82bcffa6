// A learner killed with SIGKILL mid-run and started again with --resume (ROADMAP, faults): the
// running actor goes on feeding the new learner, whose policy versions continue above every
// version the dead one published, so the actor accepts them instead of rejecting them as stale.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <thread>

#include "../support/child_process.hpp"
#include "../support/dds_listener.hpp"
#include "l2f/learner/checkpoint.hpp"

namespace l2f {
namespace {

using namespace std::chrono_literals;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 153;

TEST(LearnerRestart, VersionsContinueAboveWhatTheKilledLearnerPublished) {
  const std::string dir = test::scratch_directory("l2f-learner-restart");
  const std::string run_dir = dir + "/run";
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string domain = std::to_string(kDomain);

  test::DdsListener listener(kDomain);
  auto learner = std::make_unique<test::ChildProcess>(
      std::vector<std::string>{test::binary("l2f-learner"), "--config", config, "--run-dir", run_dir, "--steps", "10000000",
                               "--domain-id", domain, "--workers", "1"},
      dir + "/learner.log");
  test::ChildProcess actor({test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "1", "--domain-id", domain},
                           dir + "/actor.log");

  // Past the first periodic checkpoint (every 10,000 steps in the small config) and on, so that
  // the learner has published versions the checkpoint does not know.
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "steps_ingested") >= 15000; }, 120s))
      << learner->log();
  ASSERT_FALSE(learner::list_periodic_checkpoints(run_dir + "/checkpoints").empty()) << learner->log();

  learner->signal(SIGKILL);
  ASSERT_TRUE(learner->wait(10s).has_value());
  std::this_thread::sleep_for(200ms);  // the listener takes what was on its way
  const auto before = listener.policy_versions();
  ASSERT_FALSE(before.empty());
  const std::uint64_t last_before = *std::max_element(before.begin(), before.end());
  const auto checkpoint = learner::read_checkpoint(learner::list_periodic_checkpoints(run_dir + "/checkpoints").back(),
                                                   nullptr);
  EXPECT_LT(checkpoint.service().policy_version(), last_before)
      << "the scenario needs versions published after the newest checkpoint";

  learner = std::make_unique<test::ChildProcess>(
      std::vector<std::string>{test::binary("l2f-learner"), "--run-dir", run_dir, "--resume", "--steps", "10000000",
                               "--domain-id", domain, "--workers", "1"},
      dir + "/learner-resumed.log");
  // The actor (never restarted) acts with the resumed learner's versions: they are above the
  // dead learner's, or the actor would have rejected them as stale.
  EXPECT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "0") > last_before; }, 60s))
      << "actor 0 acts with version " << listener.status_policy_version("actor", "0") << ", the killed learner "
      << "published up to " << last_before << "\nresumed learner log:\n" << learner->log() << "\nactor log:\n"
      << actor.log();
  const auto all = listener.policy_versions();
  ASSERT_GT(all.size(), before.size());
  EXPECT_GT(all[before.size()], last_before) << "the resumed learner's first version";
  EXPECT_TRUE(listener.wait_for(
      [&] {
        return listener.metric("learner", "0", "steps_ingested") >
               static_cast<double>(checkpoint.service().inserted_steps()) + 2000;
      },
      60s))
      << "the resumed learner does not ingest the running actor's transitions:\n" << learner->log();
  // No batch is refused; only the rest of the episodes the crash cut (their earlier steps died
  // with the killed learner) are rejected step by step: at most one episode per environment.
  for (const char* reason : {"out_of_order", "stale_incarnation", "foreign_run", "environment_mismatch"})
    EXPECT_EQ(listener.metric("learner", "0", std::string("rejected_batches_") + reason, 0), 0) << reason;
  EXPECT_LE(listener.metric("learner", "0", "rejected_steps"), 2 * 500) << learner->log();

  actor.signal(SIGTERM);
  const auto actor_code = actor.wait(20s);
  ASSERT_TRUE(actor_code.has_value()) << actor.log();
  EXPECT_EQ(*actor_code, 0) << actor.log();
  learner->signal(SIGTERM);
  const auto learner_code = learner->wait(60s);
  ASSERT_TRUE(learner_code.has_value()) << learner->log();
  EXPECT_EQ(*learner_code, 0) << learner->log();
}

}  // namespace
}  // namespace l2f
