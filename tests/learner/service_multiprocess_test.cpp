// The service as separate processes on loopback: learner, two actors, a late actor and the
// evaluator, checked against what they really published on the DDS topics.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <nlohmann/json.hpp>

#include "../support/child_process.hpp"
#include "../support/dds_listener.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/learner/service.hpp"

namespace l2f {
namespace {

using namespace std::chrono_literals;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 151;

class NoTransitions final : public learner::TransitionSource {
 public:
  std::size_t take(std::vector<learner::IncomingBatch>& out, std::size_t) override {
    out.clear();
    return 0;
  }
  void wait(std::chrono::milliseconds) override {}
};
class NoPolicies final : public learner::PolicyPublisher {
 public:
  void publish(const policy::PolicySnapshot*, const policy::PolicySnapshot&) override {}
};
class NoReports final : public learner::LearnerReporter {
 public:
  void heartbeat(const std::string&, std::uint64_t, std::uint64_t) override {}
  void metrics(std::uint64_t, const std::vector<std::pair<std::string, double>>&) override {}
};

TEST(ServiceMultiProcess, LearnerActorsAndEvaluatorOverLoopback) {
  const std::string dir = test::scratch_directory("l2f-service-test");
  const std::string run_dir = dir + "/run";
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string domain = std::to_string(kDomain);

  test::DdsListener listener(kDomain);
  test::ChildProcess learner({test::binary("l2f-learner"), "--config", config, "--run-dir", run_dir, "--steps", "1000000",
                              "--domain-id", domain, "--workers", "1"},
                             dir + "/learner.log");
  test::ChildProcess actor0({test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "1", "--domain-id", domain},
                            dir + "/actor0.log");
  test::ChildProcess actor1({test::binary("l2f-actor"), "--actor-id", "1", "--envs", "2", "--seed", "2", "--domain-id", domain},
                            dir + "/actor1.log");
  test::ChildProcess evaluator({test::binary("l2f-evaluator"), "follow", "--run-dir", run_dir, "--every-steps", "4000",
                                "--episodes", "8", "--domain-id", domain},
                               dir + "/evaluator.log");
  // A second evaluator flies the figure eight live on the same run (FACTS section 5).
  test::ChildProcess tracker({test::binary("l2f-evaluator"), "follow", "--evaluator-id", "1", "--run-dir", run_dir,
                              "--every-steps", "4000", "--benchmark", "tracking", "--interval-s", "5.5", "--cycles",
                              "1", "--domain-id", domain},
                             dir + "/tracker.log");

  // Both actors' transitions arrive and training runs past the warm-up.
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "steps_ingested") >= 12000; }, 90s))
      << "learner did not ingest 12000 steps; learner log:\n" << learner.log() << "\nactor 0 log:\n" << actor0.log();
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "batches_from_actor_0") > 0; }, 10s))
      << "no batch from actor 0";
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "batches_from_actor_1") > 0; }, 10s))
      << "no batch from actor 1";
  EXPECT_GT(listener.metric("learner", "0", "critic_updates"), 0) << "no critic update after the warm-up";

  // The policy version rises, and the actors act with versions above 0.
  ASSERT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "0") > 1; }, 30s))
      << "actor 0 never reported a policy version above 1";
  EXPECT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "1") > 0; }, 10s))
      << "actor 1 never reported acting with a policy";
  const auto versions = listener.policy_versions();
  ASSERT_GE(versions.size(), 2u) << "fewer than two policy versions published";
  for (std::size_t i = 1; i < versions.size(); ++i)
    EXPECT_GT(versions[i], versions[i - 1]) << "policy versions must rise: " << versions[i - 1] << " then "
                                            << versions[i];

  // A late actor gets the current weights at once (transient-local policy topic).
  const std::uint64_t current = listener.policy_versions().back();
  test::ChildProcess late({test::binary("l2f-actor"), "--actor-id", "7", "--envs", "1", "--seed", "3", "--domain-id", domain},
                          dir + "/actor7.log");
  EXPECT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "7") >= current; }, 10s))
      << "late actor acts with version " << listener.status_policy_version("actor", "7") << ", current " << current
      << "; its log:\n" << late.log();

  // An actor killed with SIGKILL and started again with the same id is a new stream of the same
  // actor: its batches are taken (not rejected as out of order) and the restart is counted.
  actor0.signal(SIGKILL);
  ASSERT_TRUE(actor0.wait(10s).has_value());
  const double batches_before_restart = listener.metric("learner", "0", "batches_from_actor_0");
  test::ChildProcess actor0b({test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "4", "--domain-id", domain},
                             dir + "/actor0b.log");
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "actor_restarts") >= 1; }, 30s))
      << "the restarted actor 0 was not seen as a restart; its log:\n" << actor0b.log();
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "batches_from_actor_0") >= 3; }, 30s))
      << "batches of the restarted actor 0 do not arrive";
  EXPECT_GT(batches_before_restart, 0);

  // The evaluator publishes results.
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("evaluator", "0", "survival_rate", -1) >= 0; }, 60s))
      << "no evaluation published; evaluator log:\n" << evaluator.log();
  // Every tracking result carries `terminated`; its RMSE is NaN while the policy still leaves the
  // box before the end of the 2 s ramp.
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("evaluator", "1", "terminated", -1) >= 0; }, 60s))
      << "no live tracking result published; its log:\n" << tracker.log();

  // SIGTERM ends every process with exit code 0; the learner leaves a checkpoint.
  for (auto* child : {&late, &actor0b, &actor1, &evaluator, &tracker}) child->signal(SIGTERM);
  for (auto* child : {&late, &actor0b, &actor1, &evaluator, &tracker}) {
    const auto code = child->wait(20s);
    ASSERT_TRUE(code.has_value()) << "process " << child->pid() << " did not stop within 20 s:\n" << child->log();
    EXPECT_EQ(*code, 0) << "exit code of process " << child->pid() << ":\n" << child->log();
  }
  const double gaps = listener.metric("learner", "0", "sequence_gaps");
  const double ingested = listener.metric("learner", "0", "steps_ingested");
  learner.signal(SIGTERM);
  const auto learner_code = learner.wait(60s);
  ASSERT_TRUE(learner_code.has_value()) << "learner did not stop within 60 s:\n" << learner.log();
  EXPECT_EQ(*learner_code, 0) << learner.log();
  EXPECT_EQ(gaps, 0) << "sequence gaps in the transitions";
  EXPECT_EQ(listener.metric("learner", "0", "rejected_steps"), 0) << "steps rejected by the learner";

  ASSERT_TRUE(std::filesystem::exists(run_dir + "/checkpoint.pb")) << learner.log();
  ASSERT_TRUE(std::filesystem::exists(run_dir + "/policy.pb")) << learner.log();
  NoTransitions source;
  NoPolicies publisher;
  NoReports reporter;
  const auto resumed = learner::LearnerService::resume(run_dir + "/checkpoint.pb", 0, source, publisher, reporter);
  EXPECT_GE(static_cast<double>(resumed->inserted_steps()), ingested) << "resumed step count";
  EXPECT_GE(resumed->policy_version(), versions.back()) << "resumed policy version";
  EXPECT_EQ(resumed->replay().size(), std::min<std::size_t>(resumed->inserted_steps(), 100000))
      << "replay buffer restored from the checkpoint";

  // Both evaluators appended their results to the run's evaluations.jsonl, each line naming
  // its evaluator and benchmark.
  std::map<std::string, int> lines_by_evaluator;
  std::ifstream evaluations(run_dir + "/evaluations.jsonl");
  for (std::string line; std::getline(evaluations, line);) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "evaluations.jsonl line is not JSON: " << line;
    const std::string id = j.value("evaluator_id", std::string("?"));
    ++lines_by_evaluator[id + ":" + j.value("benchmark", std::string("?"))];
  }
  EXPECT_GT(lines_by_evaluator["0:hover"], 0) << ::testing::PrintToString(lines_by_evaluator);
  EXPECT_GT(lines_by_evaluator["1:tracking"], 0) << ::testing::PrintToString(lines_by_evaluator);
}

}  // namespace
}  // namespace l2f
