// Writes the seed corpus of every fuzz target from real data (fuzz/run.sh runs it when a
// corpus directory is empty): a real actor's transition batch, a learner's policy snapshot and
// run configuration, a status and a metrics sample, the configs in deploy/configs, a small
// learner checkpoint with its replay buffer. Usage: make_seeds <corpus directory>.
#include <CLI/CLI.hpp>
#include <dds/ddsi/ddsi_cdrstream.h>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "l2f/actor/actor.hpp"
#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/file_io.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/run_config.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/policy.hpp"

namespace fs = std::filesystem;

namespace {

void write(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

// Encoding byte 0 (little-endian XCDR2, see cdr_input.hpp) followed by the sample's CDR.
template <typename Sample>
std::string cdr(const Sample& sample, const dds_topic_descriptor_t& descriptor) {
  dds_ostream_t os;
  dds_ostream_init(&os, 0, 2);
  dds_stream_write(&os, reinterpret_cast<const char*>(&sample), descriptor.m_ops);
  std::string bytes(1, '\0');
  bytes.append(reinterpret_cast<const char*>(os.m_buffer), os.m_index);
  dds_ostream_fini(&os);
  return bytes;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-fuzz-make-seeds: writes a seed corpus (real inputs of every parser) for the fuzz targets, "
               "one folder per target under CORPUS_DIR (fuzz/run.sh calls it)"};
  std::string corpus_dir;
  app.add_option("corpus_dir", corpus_dir, "folder to write <target>/<seed> files into")->required();
  L2F_CLI_PARSE(app, argc, argv);
  const fs::path out = corpus_dir;
  l2f::config::RunConfig config;
  l2f::config::validate(config);
  const auto parameters = l2f::environment_parameters<float>(config.environment());

  // Transitions of a real actor (hover-ish policy), one batch of 64 steps.
  l2f::actor::VectorAdder adder;
  l2f::actor::ActorOptions options;
  options.environments = 4;
  l2f::actor::QuadrotorActor actor(parameters, options, &adder);
  auto policy = std::make_shared<l2f::actor::VersionedPolicy>();
  policy->act = [](const Eigen::MatrixXf&, Eigen::MatrixXf& actions) { actions.setConstant(0.33f); };
  actor.set_policy(policy);
  for (int t = 0; t < 16; ++t) actor.step();
  l2f::idl::TransitionBatchHeader header{"run-seed", 0, 1, 1, l2f::config::environment_hash(config.environment()), 1};
  l2f::dds::OwnedSample<l2f_wire_TransitionBatch> batch(l2f_wire_TransitionBatch_desc);
  l2f::idl::to_wire(header, adder.steps, *batch);
  write(out / "fuzz_cdr_transitions" / "actor-batch", cdr(*batch, l2f_wire_TransitionBatch_desc));

  // A policy snapshot of a fresh small actor network.
  l2f::config::Td3Config td3_config;
  td3_config.mutable_actor()->set_hidden_width(8);
  td3_config.mutable_critic()->set_hidden_width(8);
  l2f::learner::Td3 td3(td3_config, parameters.actor_observation_size(), l2f::layout::kCriticObservationSize, 1, 1);
  l2f::policy::SnapshotInfo info;
  info.run_id = "run-seed";
  info.policy_version = 3;
  const auto snapshot = l2f::policy::build_snapshot(td3.actor_target(), info);
  write(out / "fuzz_policy_snapshot" / "policy", snapshot.SerializeAsString());
  l2f::dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> policy_wire(l2f_msg_dds__PolicySnapshot__desc);
  l2f::idl::to_wire(snapshot, *policy_wire);
  write(out / "fuzz_cdr_policy" / "policy", cdr(*policy_wire, l2f_msg_dds__PolicySnapshot__desc));

  l2f::dds::OwnedSample<l2f_wire_RunConfiguration> run_config(l2f_wire_RunConfiguration_desc);
  l2f::idl::to_wire("run-seed", config, *run_config);
  write(out / "fuzz_cdr_run_config" / "paper", cdr(*run_config, l2f_wire_RunConfiguration_desc));

  l2f::idl::Status status;
  status.role = "actor";
  status.id = "0";
  status.state = "running";
  status.host = "host";
  l2f::dds::OwnedSample<l2f_wire_Status> status_wire(l2f_wire_Status_desc);
  l2f::idl::to_wire(status, *status_wire);
  write(out / "fuzz_cdr_status" / "running", cdr(*status_wire, l2f_wire_Status_desc));

  l2f::idl::Metrics metrics;
  metrics.source_role = "learner";
  metrics.source_id = "0";
  metrics.values = {{"steps_ingested", 1000}, {"critic_loss", 0.5}};
  l2f::dds::OwnedSample<l2f_wire_Metrics> metrics_wire(l2f_wire_Metrics_desc);
  l2f::idl::to_wire(metrics, *metrics_wire);
  write(out / "fuzz_cdr_metrics" / "learner", cdr(*metrics_wire, l2f_wire_Metrics_desc));

  for (const char* name : {"paper", "precise"}) {
    const auto text = l2f::read_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/" + name + ".textproto");
    if (text) write(out / "fuzz_config_text" / name, *text);
  }
  write(out / "fuzz_config_text" / "defaults", l2f::config::to_text(config));

  // A checkpoint with a small replay buffer holding the actor's steps.
  l2f::checkpoint::CheckpointHeader checkpoint;
  *checkpoint.mutable_config() = config;
  checkpoint.mutable_config()->mutable_td3()->CopyFrom(td3_config);
  checkpoint.mutable_config()->mutable_td3()->set_replay_capacity(256);
  l2f::learner::save_td3(td3, checkpoint.mutable_td3());
  l2f::learner::ReplayBuffer replay(256, parameters.action_history_length);
  for (const auto& step : adder.steps) replay.add(step);
  const std::string path = (out / "fuzz_checkpoint" / "small").string();
  fs::create_directories(out / "fuzz_checkpoint");
  l2f::learner::write_checkpoint(path, checkpoint, &replay, l2f::learner::CheckpointWriteOptions{false});
  l2f::learner::write_checkpoint(path + "-no-replay", checkpoint, nullptr, l2f::learner::CheckpointWriteOptions{false});
  return 0;
}
