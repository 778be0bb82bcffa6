// Wire converters: policy snapshots, transition batches, metrics, status and run configuration
// survive to_wire -> from_wire unchanged, and malformed samples are rejected with a reason.
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "l2f/config.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/run_config.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/rng.hpp"

namespace l2f::idl {
namespace {

using learner::StepRecord;
using PolicyWire = dds::OwnedSample<l2f_msg_dds__PolicySnapshot_>;
using BatchWire = dds::OwnedSample<l2f_wire_TransitionBatch>;

// The paper's actor (FACTS section 4: 146 -> 64 -> 64 -> 4, tanh) with random weights and every
// field of the snapshot set.
policy::PolicySnapshot paper_snapshot(std::uint64_t seed) {
  Rng rng(seed);
  policy::PolicySnapshot s;
  s.set_format_version(1);
  s.set_run_id("run-" + std::to_string(seed));
  s.set_policy_version(42 + seed);
  s.set_training_step(123456);
  const int sizes[] = {146, 64, 64, 4};
  for (int l = 0; l < 3; ++l) {
    auto* layer = s.add_layers();
    layer->set_input_size(sizes[l]);
    layer->set_output_size(sizes[l + 1]);
    layer->set_activation(l == 2 ? policy::FAST_TANH : policy::TANH);
    for (int i = 0; i < sizes[l] * sizes[l + 1]; ++i) layer->add_weights(static_cast<float>(rng.uniform(-1, 1)));
    for (int i = 0; i < sizes[l + 1]; ++i) layer->add_biases(static_cast<float>(rng.uniform(-1, 1)));
  }
  s.set_observation_layout("p,R,v,w,action_history");
  s.set_observation_size(146);
  s.set_action_size(4);
  s.set_action_meaning("u = (a + 1) / 2, thrust 0.15 u^2 N");
  s.set_motor_order("R0,R1,R2,R3");
  s.set_action_history_length(32);
  s.set_action_history_rate_hz(100);
  s.set_position_offset_clip_m(0.6);
  s.set_velocity_offset_clip_mps(2.0);
  for (int i = 0; i < 146; ++i) s.add_test_observation(static_cast<float>(rng.uniform(-1, 1)));
  for (int i = 0; i < 4; ++i) s.add_test_action(static_cast<float>(rng.uniform(-1, 1)));
  s.set_checksum_crc32(0xDEADBEEFu);
  s.set_environment_hash(0x0123456789ABCDEFull);
  s.set_hover_throttle(0.664417);
  return s;
}

std::string difference(const google::protobuf::Message& a, const google::protobuf::Message& b) {
  std::string report;
  google::protobuf::util::MessageDifferencer differencer;
  differencer.ReportDifferencesToString(&report);
  differencer.Compare(a, b);
  return report;
}

TEST(PolicyConversion, PaperActorIsLossless) {
  const auto snapshot = paper_snapshot(1);
  PolicyWire wire(l2f_msg_dds__PolicySnapshot__desc);
  to_wire(snapshot, *wire);
  EXPECT_EQ(wire->weights._length, 146u * 64 + 64 * 64 + 64 * 4) << "flattened weights";
  EXPECT_EQ(wire->biases._length, 64u + 64 + 4) << "flattened biases";
  policy::PolicySnapshot back;
  const auto rejection = from_wire(*wire, back);
  ASSERT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(snapshot, back)) << difference(snapshot, back);
}

TEST(PolicyConversion, ReusedSampleCarriesOnlyTheNewSnapshot) {
  PolicyWire wire(l2f_msg_dds__PolicySnapshot__desc);
  to_wire(paper_snapshot(1), *wire);
  // A smaller network and no test vector into the same sample: nothing of the first may remain.
  policy::PolicySnapshot small;
  small.set_run_id("small");
  auto* layer = small.add_layers();
  layer->set_input_size(2);
  layer->set_output_size(1);
  layer->set_activation(policy::IDENTITY);
  layer->add_weights(0.5f);
  layer->add_weights(-0.25f);
  layer->add_biases(0.125f);
  to_wire(small, *wire);
  policy::PolicySnapshot back;
  const auto rejection = from_wire(*wire, back);
  ASSERT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
  // Unset fields come back as their defaults, set: equivalent, not equal.
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equivalent(small, back)) << difference(small, back);
  EXPECT_EQ(back.test_observation_size(), 0) << "test observation of the previous snapshot leaked";
}

TEST(PolicyConversion, InconsistentLayerCannotBeSent) {
  auto snapshot = paper_snapshot(2);
  snapshot.mutable_layers(1)->mutable_weights()->RemoveLast();
  PolicyWire wire(l2f_msg_dds__PolicySnapshot__desc);
  EXPECT_THROW(to_wire(snapshot, *wire), std::invalid_argument);
}

// Each corruption of a valid sample and the reason it must be rejected with.
TEST(PolicyConversion, MalformedSamplesAreRejectedWithTheirReason) {
  const auto snapshot = paper_snapshot(3);
  struct Case {
    const char* reason;
    void (*corrupt)(l2f_msg_dds__PolicySnapshot_&);
  };
  const Case cases[] = {
      {"unsupported_format_version", [](l2f_msg_dds__PolicySnapshot_& w) { w.format_version = 2; }},
      {"weights_size", [](l2f_msg_dds__PolicySnapshot_& w) { w.weights._length -= 1; }},
      {"biases_size", [](l2f_msg_dds__PolicySnapshot_& w) { w.biases._length -= 1; }},
      {"non_finite", [](l2f_msg_dds__PolicySnapshot_& w) { w.weights._buffer[17] = std::nanf(""); }},
      {"non_finite",
       [](l2f_msg_dds__PolicySnapshot_& w) { w.biases._buffer[3] = std::numeric_limits<float>::infinity(); }},
      {"non_finite", [](l2f_msg_dds__PolicySnapshot_& w) { w.test_action._buffer[0] = std::nanf(""); }},
      {"unknown_activation", [](l2f_msg_dds__PolicySnapshot_& w) { w.layer_activations._buffer[1] = 9; }},
      {"layer_count_mismatch", [](l2f_msg_dds__PolicySnapshot_& w) { w.layer_activations._length = 2; }},
      {"layer_chain", [](l2f_msg_dds__PolicySnapshot_& w) { w.layer_input_sizes._buffer[1] = 63; }},
      {"layer_size", [](l2f_msg_dds__PolicySnapshot_& w) { w.layer_output_sizes._buffer[2] = 0; }},
      {"test_vector_size", [](l2f_msg_dds__PolicySnapshot_& w) { w.test_observation._length = 145; }},
      {"malformed_sequence", [](l2f_msg_dds__PolicySnapshot_& w) {
         dds_free(w.biases._buffer);
         w.biases._buffer = nullptr;
         w.biases._maximum = 0;
       }},
  };
  for (const auto& c : cases) {
    PolicyWire wire(l2f_msg_dds__PolicySnapshot__desc);
    to_wire(snapshot, *wire);
    c.corrupt(*wire);
    policy::PolicySnapshot back;
    const auto rejection = from_wire(*wire, back);
    ASSERT_TRUE(rejection) << "expected rejection " << c.reason << ", got acceptance";
    EXPECT_EQ(rejection->reason, c.reason) << "detail: " << rejection->detail;
    EXPECT_FALSE(rejection->detail.empty()) << c.reason;
  }
}

// Steps of two environments of actor 7: an episode that terminates, one that is truncated, and
// one still running at the end of the batch.
std::vector<StepRecord> sample_steps(std::size_t count, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<StepRecord> steps(count);
  for (std::size_t i = 0; i < count; ++i) {
    auto& s = steps[i];
    s.actor_id = 7;
    s.env_id = static_cast<std::uint32_t>(i % 2);
    s.episode_id = 1000 + i / 10;
    s.step_in_episode = static_cast<std::uint32_t>(i % 10);
    for (auto& v : s.actor_state) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : s.critic_observation) v = static_cast<float>(rng.uniform(-5, 5));
    for (auto& v : s.action) v = static_cast<float>(rng.uniform(-1, 1));
    s.reward = 1;
    s.initial_history_action = i % 3 == 0 ? 0.328834f : 0.0f;
    s.terminated = i % 10 == 9 && i % 20 != 19;
    s.truncated = i % 20 == 19;
    if (s.terminated || s.truncated) {
      for (auto& v : s.next_actor_state) v = static_cast<float>(rng.uniform(-1, 1));
      for (auto& v : s.next_critic_observation) v = static_cast<float>(rng.uniform(-5, 5));
    }
  }
  return steps;
}

// Empty when equal, else the first field that differs.
std::string step_difference(const StepRecord& a, const StepRecord& b) {
  if (a.actor_id != b.actor_id) return "actor_id";
  if (a.env_id != b.env_id) return "env_id";
  if (a.episode_id != b.episode_id) return "episode_id";
  if (a.step_in_episode != b.step_in_episode) return "step_in_episode";
  if (a.actor_state != b.actor_state) return "actor_state";
  if (a.critic_observation != b.critic_observation) return "critic_observation";
  if (a.action != b.action) return "action";
  if (a.reward != b.reward) return "reward";
  if (a.terminated != b.terminated) return "terminated";
  if (a.truncated != b.truncated) return "truncated";
  if (a.initial_history_action != b.initial_history_action) return "initial_history_action";
  if (a.next_actor_state != b.next_actor_state) return "next_actor_state";
  if (a.next_critic_observation != b.next_critic_observation) return "next_critic_observation";
  return "";
}

TransitionBatchHeader sample_header() {
  return TransitionBatchHeader{"run-x", 7, 99, 12, 0xFEEDFACECAFEBEEFull, 1765600000123456789ull};
}

TEST(TransitionConversion, BatchIsLosslessAcrossBufferReuse) {
  BatchWire wire(l2f_wire_TransitionBatch_desc);
  std::vector<StepRecord> back;
  TransitionBatchHeader header_back;
  // Grow, shrink, grow again: the reused sample must hold exactly the latest batch.
  for (const std::size_t count : {64u, 8u, 100u, 0u, 64u}) {
    const auto steps = sample_steps(count, count + 1);
    const auto header = sample_header();
    to_wire(header, steps, *wire);
    const auto rejection = from_wire(*wire, header_back, back);
    ASSERT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
    EXPECT_EQ(header_back.run_id, header.run_id);
    EXPECT_EQ(header_back.actor_id, header.actor_id);
    EXPECT_EQ(header_back.batch_sequence_number, header.batch_sequence_number);
    EXPECT_EQ(header_back.policy_version, header.policy_version);
    EXPECT_EQ(header_back.environment_hash, header.environment_hash);
    EXPECT_EQ(header_back.actor_incarnation, header.actor_incarnation);
    ASSERT_EQ(back.size(), steps.size()) << "steps of a batch of " << count;
    for (std::size_t i = 0; i < steps.size(); ++i)
      ASSERT_EQ(step_difference(steps[i], back[i]), "") << "step " << i << " of a batch of " << count;
  }
}

TEST(TransitionConversion, NextObservationTravelsOnlyWithFinalSteps) {
  const auto steps = sample_steps(20, 5);
  BatchWire wire(l2f_wire_TransitionBatch_desc);
  to_wire(sample_header(), steps, *wire);
  for (std::size_t i = 0; i < steps.size(); ++i)
    EXPECT_EQ(wire->steps._buffer[i].final_observation._length, steps[i].terminated || steps[i].truncated ? 1u : 0u)
        << "step " << i;
}

TEST(TransitionConversion, TooLargeBatchCannotBeSent) {
  const std::vector<StepRecord> steps(kMaxStepsPerBatch + 1);
  BatchWire wire(l2f_wire_TransitionBatch_desc);
  EXPECT_THROW(to_wire(sample_header(), steps, *wire), std::invalid_argument);
}

TEST(TransitionConversion, MalformedBatchesAreRejectedWithTheirReason) {
  const auto steps = sample_steps(20, 6);  // step 9 terminates, step 19 is truncated
  struct Case {
    const char* reason;
    void (*corrupt)(l2f_wire_TransitionBatch&);
  };
  const Case cases[] = {
      {"non_finite", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[3].actor_state[5] = std::nanf(""); }},
      {"non_finite", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[4].critic_observation[29] = INFINITY; }},
      {"non_finite", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[0].action[2] = std::nanf(""); }},
      {"non_finite", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[1].reward = std::nanf(""); }},
      {"non_finite", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[2].initial_history_action = -INFINITY; }},
      {"non_finite",
       [](l2f_wire_TransitionBatch& w) { w.steps._buffer[9].final_observation._buffer[0].next_actor_state[0] = NAN; }},
      {"non_finite",
       [](l2f_wire_TransitionBatch& w) {
         w.steps._buffer[19].final_observation._buffer[0].next_critic_observation[29] = NAN;
       }},
      {"final_observation_size", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[9].final_observation._length = 0; }},
      {"final_observation_size", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[9].terminated = false; }},
      {"final_observation_size", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[3].truncated = true; }},
      {"actor_id_mismatch", [](l2f_wire_TransitionBatch& w) { w.steps._buffer[5].actor_id = 8; }},
      {"too_many_steps", [](l2f_wire_TransitionBatch& w) { w.steps._length = kMaxStepsPerBatch + 1; }},
      {"malformed_sequence",
       [](l2f_wire_TransitionBatch& w) {
         auto& sequence = w.steps._buffer[19].final_observation;
         dds_free(sequence._buffer);
         sequence._buffer = nullptr;
         sequence._maximum = 0;
       }},
  };
  for (const auto& c : cases) {
    BatchWire wire(l2f_wire_TransitionBatch_desc);
    to_wire(sample_header(), steps, *wire);
    const std::uint32_t real_length = wire->steps._length;
    c.corrupt(*wire);
    TransitionBatchHeader header;
    std::vector<StepRecord> back;
    const auto rejection = from_wire(*wire, header, back);
    wire->steps._length = real_length;  // so the owner frees what it allocated
    ASSERT_TRUE(rejection) << "expected rejection " << c.reason << ", got acceptance";
    EXPECT_EQ(rejection->reason, c.reason) << "detail: " << rejection->detail;
  }
}

TEST(MetricsConversion, RoundTripAndRejections) {
  const Metrics metrics{"learner", "0", 1.7e9, 5000, {{"transitions_per_s", 1234.5}, {"critic_loss", 0.25},
                                                      {"final_position_error_m", std::nan("")}}};
  dds::OwnedSample<l2f_wire_Metrics> wire(l2f_wire_Metrics_desc);
  to_wire(metrics, *wire);
  Metrics back;
  auto rejection = from_wire(*wire, back);
  ASSERT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
  EXPECT_EQ(back.source_role, metrics.source_role);
  EXPECT_EQ(back.source_id, metrics.source_id);
  EXPECT_EQ(back.time_s, metrics.time_s);
  EXPECT_EQ(back.training_step, metrics.training_step);
  ASSERT_EQ(back.values.size(), 3u);
  EXPECT_EQ(back.values[0], metrics.values[0]);
  EXPECT_EQ(back.values[1], metrics.values[1]);
  EXPECT_EQ(back.values[2].first, "final_position_error_m");
  EXPECT_TRUE(std::isnan(back.values[2].second)) << "NaN stands for 'not available'";

  auto broken = metrics;
  broken.values[1].first = "";
  to_wire(broken, *wire);
  rejection = from_wire(*wire, back);
  ASSERT_TRUE(rejection);
  EXPECT_EQ(rejection->reason, "bad_name");
  broken = metrics;
  broken.time_s = std::nan("");
  to_wire(broken, *wire);
  rejection = from_wire(*wire, back);
  ASSERT_TRUE(rejection);
  EXPECT_EQ(rejection->reason, "non_finite");
}

TEST(StatusConversion, RoundTripAndRejections) {
  const Status status{"actor", "3", "running", 17, 90000, 1.7e9, 1.0, 4242, "host-a"};
  dds::OwnedSample<l2f_wire_Status> wire(l2f_wire_Status_desc);
  to_wire(status, *wire);
  Status back;
  auto rejection = from_wire(*wire, back);
  ASSERT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
  EXPECT_EQ(back.role, status.role);
  EXPECT_EQ(back.id, status.id);
  EXPECT_EQ(back.state, status.state);
  EXPECT_EQ(back.policy_version, status.policy_version);
  EXPECT_EQ(back.step, status.step);
  EXPECT_EQ(back.time_s, status.time_s);
  EXPECT_EQ(back.heartbeat_period_s, status.heartbeat_period_s);
  EXPECT_EQ(back.process_id, status.process_id);
  EXPECT_EQ(back.host, status.host);
  auto broken = status;
  broken.heartbeat_period_s = 0;
  to_wire(broken, *wire);
  rejection = from_wire(*wire, back);
  ASSERT_TRUE(rejection);
  EXPECT_EQ(rejection->reason, "bad_heartbeat_period");
}

TEST(RunConfigConversion, RoundTripKeepsTheEnvironmentAndChecksItsHash) {
  config::RunConfig run_config;
  run_config.mutable_environment()->mutable_dynamics()->set_mass_kg(0.03);
  dds::OwnedSample<l2f_wire_RunConfiguration> wire(l2f_wire_RunConfiguration_desc);
  to_wire("run-7", run_config, *wire);
  RunConfiguration back;
  auto rejection = from_wire(*wire, back);
  ASSERT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
  EXPECT_EQ(back.run_id, "run-7");
  EXPECT_EQ(back.environment_hash, config::environment_hash(run_config.environment()));
  EXPECT_EQ(back.run_config.environment().dynamics().mass_kg(), 0.03);

  wire->environment_hash ^= 1;
  rejection = from_wire(*wire, back);
  ASSERT_TRUE(rejection);
  EXPECT_EQ(rejection->reason, "environment_hash_mismatch");

  dds::assign_string(wire->run_config_text, "environment { no_such_field: 1 }");
  rejection = from_wire(*wire, back);
  ASSERT_TRUE(rejection);
  EXPECT_EQ(rejection->reason, "config_parse");
}

}  // namespace
}  // namespace l2f::idl
