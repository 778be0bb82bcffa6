// An adversary on the same host, written only from idl/*.idl, against a running learner, actor
// and live evaluator (the wire-trust issue's cases): finite absurd transitions, inconsistent
// flags and ids out of range, a stream hijack of actor 0, and a burst of rogue policies of the
// run with a version far above the learner's. Each is rejected and counted by reason, training
// goes on with a finite critic loss, actor 0's stream stays its own also across a resume, and
// neither the actor nor the evaluator is locked out of the learner's later policies.
#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

#include "../support/child_process.hpp"
#include "../support/dds_listener.hpp"
#include "l2f/actor/actor.hpp"
#include "l2f/actor/dds_adapters.hpp"
#include "l2f/config.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/policy.hpp"

namespace l2f {
namespace {

using namespace std::chrono_literals;
using learner::StepRecord;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 148;

// The adversary: a DDS participant of its own with a transitions and a policy writer.
class Adversary {
 public:
  explicit Adversary(dds_domainid_t domain)
      : participant_(domain),
        transitions_topic_(idl::transitions_topic(participant_)),
        policy_topic_(idl::policy_topic(participant_, idl::PolicyStream::kDeployed)),
        behaviour_topic_(idl::policy_topic(participant_, idl::PolicyStream::kBehaviour)),
        transitions_(participant_, transitions_topic_, idl::transitions_qos()),
        policies_(participant_, policy_topic_, idl::policy_qos()),
        behaviour_policies_(participant_, behaviour_topic_, idl::policy_qos()),
        batch_(l2f_wire_TransitionBatch_desc),
        policy_(l2f_msg_dds__PolicySnapshot__desc) {}
  const dds::Participant& participant() const { return participant_; }
  void send(const idl::TransitionBatchHeader& header, const std::vector<StepRecord>& steps) {
    idl::to_wire(header, steps, *batch_);
    ASSERT_TRUE(transitions_.wait_for_readers(1, 10s)) << "no learner matched the adversary's transitions writer";
    while (!transitions_.try_write(batch_.get())) std::this_thread::sleep_for(10ms);
  }
  // Sends on a second writer of this participant (as a further actor would): with `copies` > 0
  // the batch is `copies` copies of steps[0] (not terminal), however far past the IDL
  // converter's limit, the wire sample filled by hand as an outsider would. A writer of its own,
  // so that a sample never acknowledged cannot hold up the adversary's other batches.
  void send_as_other_actor(const idl::TransitionBatchHeader& header, const std::vector<StepRecord>& steps,
                           std::uint32_t copies = 0) {
    if (!other_) other_.emplace(participant_, transitions_topic_, idl::transitions_qos());
    ASSERT_TRUE(other_->wait_for_readers(1, 10s));
    if (copies == 0) {
      idl::to_wire(header, steps, *batch_);
      while (!other_->try_write(batch_.get())) std::this_thread::sleep_for(10ms);
      return;
    }
    ASSERT_FALSE(steps[0].terminated || steps[0].truncated);
    idl::to_wire(header, std::vector<StepRecord>{steps[0]}, *batch_);
    auto& wire = batch_->steps;
    ASSERT_EQ(wire._length, 1u);
    ASSERT_EQ(wire._buffer[0].final_observation._length, 0u);
    l2f_wire_TransitionStep one = wire._buffer[0];
    // The copies share nothing that the sample's release would free twice.
    if (one.final_observation._release) dds_free(one.final_observation._buffer);
    one.final_observation._buffer = nullptr;
    one.final_observation._maximum = 0;
    one.final_observation._release = false;
    dds_free(wire._buffer);
    wire._buffer = static_cast<l2f_wire_TransitionStep*>(dds_alloc(sizeof(l2f_wire_TransitionStep) * copies));
    for (std::uint32_t i = 0; i < copies; ++i) wire._buffer[i] = one;
    wire._length = wire._maximum = copies;
    wire._release = true;
    (void)other_->try_write(batch_.get());
    // Back to a sample of ordinary size.
    idl::to_wire(header, std::vector<StepRecord>{steps[0]}, *batch_);
  }
  // Waits until the deployed policy's `deployed` readers (evaluator, listener) and the behaviour
  // policy's `behaviour` readers (actors) matched, so that none misses the burst.
  bool wait_for_policy_readers(std::uint32_t deployed, std::uint32_t behaviour) {
    return policies_.wait_for_readers(deployed, 20s) && behaviour_policies_.wait_for_readers(behaviour, 20s);
  }
  // On both policy topics, as the learner publishes.
  void publish(const policy::PolicySnapshot& snapshot) {
    idl::to_wire(snapshot, *policy_);
    policies_.write(policy_.get());
    behaviour_policies_.write(policy_.get());
  }

 private:
  dds::Participant participant_;
  dds::Topic transitions_topic_, policy_topic_, behaviour_topic_;
  dds::Writer transitions_, policies_, behaviour_policies_;
  std::optional<dds::Writer> other_;
  dds::OwnedSample<l2f_wire_TransitionBatch> batch_;
  dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> policy_;
};

// 32 steps a real actor of `config`'s environment produced (valid in every respect).
std::vector<StepRecord> real_steps(const config::RunConfig& config, std::uint32_t actor_id) {
  actor::VectorAdder adder;
  actor::ActorOptions options;
  options.actor_id = actor_id;
  options.environments = 2;
  options.first_episode_id = actor::actor_episode_base();
  actor::QuadrotorActor a(environment_parameters<float>(config.environment()), options, &adder);
  auto policy = std::make_shared<actor::VersionedPolicy>();
  policy->act = [](const Eigen::MatrixXf&, Eigen::MatrixXf& actions) { actions.setConstant(0.3f); };
  a.set_policy(policy);
  for (int t = 0; t < 16; ++t) a.step();
  return adder.steps;
}

// deploy/cyclonedds/loopback.xml with Internal/MaxSampleSize at Cyclone's default.
std::string outsider_configuration() {
  std::ifstream file(std::string(L2F_SOURCE_DIR) + "/deploy/cyclonedds/loopback.xml");
  std::string xml((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  const std::string bound = "<MaxSampleSize>16MB</MaxSampleSize>";
  const auto at = xml.find(bound);
  if (at == std::string::npos) throw std::runtime_error("loopback.xml has no " + bound);
  xml.replace(at, bound.size(), "<MaxSampleSize>2147483647B</MaxSampleSize>");
  // An XML declaration is not allowed inside a configuration string.
  if (xml.rfind("<?xml", 0) == 0) xml.erase(0, xml.find("?>") + 2);
  return xml;
}

std::uint64_t now_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

TEST(Adversary, RejectedByReasonTrainingGoesOnAndNobodyIsLockedOut) {
  const std::string dir = test::scratch_directory("l2f-adversary");
  const std::string run_dir = dir + "/run";
  const std::string config_path = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string domain = std::to_string(kDomain);

  // This process is the outsider: its domain has the loopback configuration without the
  // sample-size bound (an adversary's own Cyclone sends what it likes). The children read
  // deploy/cyclonedds/loopback.xml as every l2f process does.
  const dds_entity_t outsider_domain = dds_create_domain(kDomain, outsider_configuration().c_str());
  ASSERT_GT(outsider_domain, 0) << dds_strretcode(outsider_domain);
  test::DdsListener listener(kDomain);
  auto learner = std::make_unique<test::ChildProcess>(
      std::vector<std::string>{test::binary("l2f-learner"), "--config", config_path, "--run-dir", run_dir, "--steps",
                               "10000000", "--domain-id", domain, "--workers", "1"},
      dir + "/learner.log");
  test::ChildProcess actor({test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "1", "--domain-id", domain},
                           dir + "/actor.log");
  test::ChildProcess evaluator({test::binary("l2f-evaluator"), "follow", "--run-dir", run_dir, "--every-steps", "2000",
                                "--episodes", "4", "--domain-id", domain},
                               dir + "/evaluator.log");
  Adversary adversary(kDomain);
  std::atomic<bool> stop{false};
  const auto run = actor::wait_for_run_configuration(adversary.participant(), stop);
  ASSERT_TRUE(run);
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "steps_ingested") >= 3000; }, 120s))
      << learner->log();
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "batches_from_actor_0") > 0; }, 10s));

  // 1 and 5: finite absurd values, inconsistent flags and ids out of range, from "actor 5".
  auto attack_header = [&](std::uint32_t actor_id, std::uint64_t sequence) {
    idl::TransitionBatchHeader h;
    h.run_id = run->run_id;
    h.environment_hash = run->environment_hash;
    h.actor_id = actor_id;
    h.batch_sequence_number = sequence;
    h.actor_incarnation = now_ns();
    return h;
  };
  const auto valid = real_steps(run->run_config, 5);
  struct Case {
    const char* reason;
    std::function<void(StepRecord&)> corrupt;
  };
  const std::vector<Case> cases{
      {"reward_not_constant", [](StepRecord& s) { s.reward = -1e30f; }},
      {"out_of_bounds", [](StepRecord& s) { s.critic_observation[20] = 1e30f; }},
      {"out_of_bounds", [](StepRecord& s) { s.actor_state[5] = 1000; }},
      {"out_of_bounds", [](StepRecord& s) { s.actor_state[13] = 1e9f; }},
      {"reward_not_constant", [](StepRecord& s) { s.reward = 1e6f; }},
      {"action_range", [](StepRecord& s) { s.action[1] = -1.5f; }},
      {"inconsistent_flags",
       [](StepRecord& s) {
         s.terminated = s.truncated = true;
         s.next_actor_state = s.actor_state;
         s.next_critic_observation = s.critic_observation;
       }},
      {"env_id_range", [](StepRecord& s) { s.env_id = 0xFFFFFFFFu; }},
  };
  std::map<std::string, int> expected;
  std::uint64_t sequence = 0;
  for (const auto& c : cases) {
    auto steps = valid;
    for (auto& s : steps) c.corrupt(s);
    adversary.send(attack_header(5, sequence++), steps);
    ++expected[c.reason];
  }
  {
    auto steps = valid;
    for (auto& s : steps) s.actor_id = 0xFFFFFFFFu;
    adversary.send(attack_header(0xFFFFFFFFu, 0), steps);
    ++expected["actor_id_range"];
  }

  // 5: a 200,000-step batch (46 MB) between two valid batches of a further actor 7. Cyclone
  // drops it on receipt (Internal/MaxSampleSize of deploy/cyclonedds/loopback.xml) and tells the
  // application nothing (0.10.2 raises no SAMPLE_LOST for it), so the learner counts it where it
  // can: as the gap it leaves in actor 7's batch sequence. Without the bound it is never
  // acknowledged and blocks every later batch of its writer.
  const auto actor7 = real_steps(run->run_config, 7);
  const std::vector<StepRecord> first_half(actor7.begin(), actor7.begin() + 16), second_half(actor7.begin() + 16, actor7.end());
  auto actor7_header = attack_header(7, 0);
  adversary.send_as_other_actor(actor7_header, first_half);
  actor7_header.batch_sequence_number = 1;
  adversary.send_as_other_actor(actor7_header, second_half, 200'000);
  actor7_header.batch_sequence_number = 2;
  adversary.send_as_other_actor(actor7_header, second_half);
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "batches_from_actor_7", 0) >= 3; }, 30s))
      << "actor 7's batch after the oversized one did not arrive; learner log:\n" << learner->log();
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "sequence_gaps", 0) >= 1; }, 10s))
      << "the oversized batch was lost without a count";

  // 2: the stream hijack of actor 0: an incarnation and a sequence number at the top of the
  // range, then a plausible incarnation from this second participant while actor 0 is live.
  auto hijack_steps = real_steps(run->run_config, 0);
  auto hijack = attack_header(0, ~std::uint64_t{0} - 255);
  hijack.actor_incarnation = ~std::uint64_t{0};
  adversary.send(hijack, hijack_steps);
  ++expected["implausible_incarnation"];
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "rejected_batches_implausible_incarnation") >= 1; },
                                20s))
      << learner->log();
  const double actor0_batches = listener.metric("learner", "0", "batches_from_actor_0");
  hijack.actor_incarnation = now_ns();
  adversary.send(hijack, hijack_steps);
  ++expected["stream_conflict"];

  // 4: a burst of rogue policies of the run: correct checksum and test vector, zero weights and
  // a full-throttle bias, versions far above the learner's.
  const std::uint64_t actor_version_before = listener.status_policy_version("actor", "0");
  learner::Td3 td3(run->run_config.td3(),
                   environment_parameters<float>(run->run_config.environment()).actor_observation_size(),
                   layout::kCriticObservationSize, 3, 1);
  nn::Mlp<float> rogue = td3.actor();
  rogue.parameters().setZero();
  rogue.parameters().tail(4).setConstant(5);
  ASSERT_TRUE(adversary.wait_for_policy_readers(2, 1));
  auto rogue_snapshot = [&](std::uint64_t k) {
    policy::SnapshotInfo info;
    info.run_id = run->run_id;
    info.policy_version = 1'000'000'000 + k;
    info.training_step = 5'000'000 + k;
    info.environment_hash = run->environment_hash;
    return policy::build_snapshot(rogue, info);
  };
  for (std::uint64_t k = 0; k < 20; ++k) adversary.publish(rogue_snapshot(k));
  // The adversary keeps at it until the actor has seen one.
  std::uint64_t k = 20;
  ASSERT_TRUE(listener.wait_for(
      [&] {
        adversary.publish(rogue_snapshot(k++));
        return listener.metric("actor", "0", "policy_rejected_not_from_learner", 0) >= 1;
      },
      30s))
      << "the actor did not refuse the rogue policy as a stranger's; its log:\n" << actor.log();

  // Every case rejected under its reason, none taken.
  for (const auto& [reason, count] : expected)
    EXPECT_TRUE(listener.wait_for(
        [&, reason = reason, count = count] {
          return listener.metric("learner", "0", "rejected_batches_" + reason, 0) >= count;
        },
        20s))
        << "learner counted " << listener.metric("learner", "0", "rejected_batches_" + reason, 0) << " batches as "
        << reason << ", expected " << count << "; learner log:\n"
        << learner->log();
  // Training goes on: actor 0's batches keep arriving, the critic loss stays finite, the actor and
  // the evaluator take the learner's later policies.
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "batches_from_actor_0") > actor0_batches + 20; },
                                30s))
      << "actor 0 was cut off; learner log:\n" << learner->log();
  const double ingested_after_attack = listener.metric("learner", "0", "steps_ingested");
  ASSERT_TRUE(listener.wait_for([&] { return listener.metric("learner", "0", "steps_ingested") > ingested_after_attack + 3000; },
                                60s));
  const double critic_loss = listener.metric("learner", "0", "critic_loss", std::nan(""));
  EXPECT_TRUE(std::isfinite(critic_loss) && critic_loss < 1000) << "critic loss " << critic_loss;
  EXPECT_EQ(listener.metric("learner", "0", "divergences"), 0);
  EXPECT_EQ(listener.metric("learner", "0", "sequence_gaps"), 1)
      << "gaps other than actor 7's oversized batch (the hijack left gaps in actor 0's stream?)";
  EXPECT_EQ(listener.metric("learner", "0", "actor_restarts"), 0) << "the hijack was taken as a restart";
  EXPECT_EQ(listener.metric("learner", "0", "batches_from_actor_5", -1), -1) << "refused batches opened a stream";
  EXPECT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "0") > actor_version_before + 2; }, 60s))
      << "the actor is locked out of the learner's later policies (version " << listener.status_policy_version("actor", "0")
      << ", before the rogue burst " << actor_version_before << "); actor log:\n" << actor.log();
  EXPECT_LT(listener.status_policy_version("actor", "0"), 1'000'000'000u) << "the actor flies the rogue policy";
  const double evaluated_before = listener.metric("evaluator", "0", "policy_version", 0);
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("evaluator", "0", "policy_version", 0) > evaluated_before; }, 90s))
      << "the evaluator stalled after the rogue burst; its log:\n" << evaluator.log();
  EXPECT_LT(listener.metric("evaluator", "0", "policy_version", 0), 1e9) << "the evaluator scored a rogue policy";
  EXPECT_TRUE(listener.wait_for([&] { return listener.metric("evaluator", "0", "rejected_policies", 0) >= 1; }, 60s))
      << "the evaluator did not refuse the rogue policy; its log:\n" << evaluator.log();

  {
    std::ifstream evaluations(run_dir + "/evaluations.jsonl");
    std::string line;
    int lines = 0;
    while (std::getline(evaluations, line)) {
      ++lines;
      EXPECT_EQ(line.find("\"policy_version\":100000"), std::string::npos) << "a rogue policy was scored: " << line;
    }
    EXPECT_GT(lines, 0);
  }

  // The hijack has no lasting effect across a resume: the checkpoint holds actor 0's own stream,
  // and actor 0 feeds the resumed learner.
  learner->signal(SIGTERM);
  const auto code = learner->wait(60s);
  ASSERT_TRUE(code.has_value()) << learner->log();
  const auto checkpoint = learner::read_checkpoint(run_dir + "/checkpoint.pb", nullptr);
  for (const auto& stream : checkpoint.service().actor_streams()) {
    EXPECT_LT(stream.incarnation(), now_ns() + 60'000'000'000ull) << "actor " << stream.actor_id();
    EXPECT_LT(stream.next_batch_sequence_number(), 1'000'000'000u) << "actor " << stream.actor_id();
  }
  const double ingested_before_resume = checkpoint.service().inserted_steps();
  learner = std::make_unique<test::ChildProcess>(
      std::vector<std::string>{test::binary("l2f-learner"), "--run-dir", run_dir, "--resume", "--domain-id", domain},
      dir + "/learner-resumed.log");
  EXPECT_TRUE(listener.wait_for(
      [&] { return listener.metric("learner", "0", "steps_ingested") > ingested_before_resume + 2000; }, 90s))
      << "actor 0 does not feed the resumed learner; its log:\n" << learner->log();
  // The resumed learner counts from 0. Actor 0's stream is bound again across the batches the
  // old learner drained at its end (a resync when they are more than a resume can skip); only
  // the replay buffer may refuse steps of the episodes they cut short (one per environment).
  EXPECT_LE(listener.metric("learner", "0", "sequence_resyncs"), 1) << learner->log();
  EXPECT_LE(listener.metric("learner", "0", "rejected_steps"), 2 * 500) << learner->log();

  for (auto* child : {&actor, &evaluator}) child->signal(SIGTERM);
  for (auto* child : {&actor, &evaluator}) EXPECT_TRUE(child->wait(20s).has_value()) << child->log();
  learner->signal(SIGTERM);
  EXPECT_TRUE(learner->wait(60s).has_value()) << learner->log();
}

}  // namespace
}  // namespace l2f
