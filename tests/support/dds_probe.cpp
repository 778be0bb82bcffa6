// l2f-test-dds-probe: one DDS participant for the security and partition tests, run as a process
// of its own so that it carries its own CYCLONEDDS_URI (its own credentials, or none). It does
// one thing and prints one JSON line on stdout:
//   --create-writer TOPIC   creates a writer on an l2f topic:  {"rc": 0 or the Cyclone code}
//   --write-policy FILE     publishes the snapshot of FILE (a policy.pb) with --policy-version on
//                           both policy topics (deployed and behaviour) every 100 ms for
//                           --seconds: {"rc", "written", "max_matched_readers"} (readers of both)
//   --listen TOPIC          counts the valid samples it receives for --seconds:
//                           {"rc", "samples", "max_matched_writers", "max_policy_version"}
// "rc" is 0 or the negative Cyclone return code of the call that failed (-13: not allowed by
// security); a participant that cannot be created reports its code under "participant_rc".
// Exits 0 when the JSON line was printed. Bounded: --seconds is at most 120.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>
#include <thread>

#include "l2f/cli.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/dds/error.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/policy.hpp"

namespace {

namespace dds = l2f::dds;
namespace idl = l2f::idl;
using Clock = std::chrono::steady_clock;

struct TopicChoice {
  dds::Topic topic;
  const dds_topic_descriptor_t* descriptor;
  dds::Qos qos;
};

TopicChoice make_topic(const dds::Participant& participant, const std::string& name) {
  if (name == "policy") return {idl::policy_topic(participant), &l2f_msg_dds__PolicySnapshot__desc, idl::policy_qos()};
  if (name == "behaviour_policy")
    return {idl::policy_topic(participant, idl::PolicyStream::kBehaviour), &l2f_msg_dds__PolicySnapshot__desc,
            idl::policy_qos()};
  if (name == "run_config")
    return {idl::run_config_topic(participant), &l2f_wire_RunConfiguration_desc, idl::run_config_qos()};
  if (name == "transitions")
    return {idl::transitions_topic(participant), &l2f_wire_TransitionBatch_desc, idl::transitions_qos()};
  if (name == "status") return {idl::status_topic(participant), &l2f_wire_Status_desc, idl::status_qos()};
  if (name == "metrics") return {idl::metrics_topic(participant), &l2f_wire_Metrics_desc, idl::metrics_qos()};
  throw std::invalid_argument("unknown topic '" + name +
                              "' (policy, behaviour_policy, run_config, transitions, status, metrics)");
}

int print_rc(const char* key, dds_return_t rc) {
  std::printf("{\"%s\": %d}\n", key, static_cast<int>(rc));
  return 0;
}

// Counts valid samples of any type (policy samples also give their version).
std::size_t take_all(const dds::Reader& reader, bool policy, std::uint64_t& max_policy_version) {
  if (policy) {
    return reader.take_each<l2f_msg_dds__PolicySnapshot_>(
        [&](const l2f_msg_dds__PolicySnapshot_& wire, const dds_sample_info_t&) {
          max_policy_version = std::max<std::uint64_t>(max_policy_version, wire.policy_version);
        });
  }
  void* samples[dds::Reader::kMaxBatch] = {};
  dds_sample_info_t infos[dds::Reader::kMaxBatch];
  const dds_return_t n = dds_take(reader.get(), samples, infos, dds::Reader::kMaxBatch, dds::Reader::kMaxBatch);
  if (n <= 0) return 0;
  std::size_t valid = 0;
  for (dds_return_t i = 0; i < n; ++i) valid += infos[i].valid_data ? 1 : 0;
  dds_return_loan(reader.get(), samples, n);
  return valid;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-test-dds-probe: one DDS participant for the security and partition tests"};
  int domain = -1;
  double seconds = 5;
  std::string create_writer, write_policy, listen;
  std::uint64_t policy_version = 1'000'000;
  app.add_option("--domain", domain, "DDS domain id")->required()->check(CLI::Range(0, 230));
  app.add_option("--seconds", seconds, "how long to write or listen [s]")->check(CLI::Range(0.0, 120.0));
  auto* mode = app.add_option_group("mode");
  mode->add_option("--create-writer", create_writer, "topic to create a writer on");
  mode->add_option("--write-policy", write_policy, "policy.pb to publish");
  mode->add_option("--listen", listen, "topic to count samples of");
  mode->require_option(1);
  app.add_option("--policy-version", policy_version, "version the published snapshot carries");
  L2F_CLI_PARSE(app, argc, argv);

  std::unique_ptr<dds::Participant> participant;
  try {
    participant = std::make_unique<dds::Participant>(domain);
  } catch (const dds::DdsError& error) {
    return print_rc("participant_rc", error.return_code());
  }
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  try {
    if (!create_writer.empty()) {
      const auto choice = make_topic(*participant, create_writer);
      const dds::Writer writer(*participant, choice.topic, choice.qos);
      return print_rc("rc", 0);
    }
    if (!write_policy.empty()) {
      auto snapshot = l2f::policy::load_snapshot(write_policy);
      snapshot.set_policy_version(policy_version);
      const auto deployed = make_topic(*participant, "policy");
      const auto behaviour = make_topic(*participant, "behaviour_policy");
      const dds::Writer deployed_writer(*participant, deployed.topic, deployed.qos);
      const dds::Writer behaviour_writer(*participant, behaviour.topic, behaviour.qos);
      dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> sample(l2f_msg_dds__PolicySnapshot__desc);
      idl::to_wire(snapshot, *sample);
      std::uint32_t max_matched = 0;
      std::uint64_t written = 0;
      while (Clock::now() < deadline) {
        max_matched = std::max(max_matched, deployed_writer.matched_readers() + behaviour_writer.matched_readers());
        deployed_writer.write(sample.get());
        behaviour_writer.write(sample.get());
        ++written;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      std::printf("{\"rc\": 0, \"written\": %llu, \"max_matched_readers\": %u}\n",
                  static_cast<unsigned long long>(written), max_matched);
      return 0;
    }
    const auto choice = make_topic(*participant, listen);
    const dds::Reader reader(*participant, choice.topic, choice.qos);
    const dds::ReadCondition data(reader);
    const dds::WaitSet waitset(*participant);
    waitset.attach(data, 1);
    std::uint64_t samples = 0, max_policy_version = 0;
    std::uint32_t max_matched = 0;
    while (Clock::now() < deadline) {
      waitset.wait(std::min<Clock::duration>(deadline - Clock::now(), std::chrono::milliseconds(100)));
      max_matched = std::max(max_matched, reader.matched_writers());
      samples += take_all(reader, listen == "policy" || listen == "behaviour_policy", max_policy_version);
    }
    std::printf("{\"rc\": 0, \"samples\": %llu, \"max_matched_writers\": %u, \"max_policy_version\": %llu}\n",
                static_cast<unsigned long long>(samples), max_matched,
                static_cast<unsigned long long>(max_policy_version));
    return 0;
  } catch (const dds::DdsError& error) {
    return print_rc("rc", error.return_code());
  } catch (const std::exception& error) {
    std::fprintf(stderr, "l2f-test-dds-probe: %s\n", error.what());
    return 1;
  }
}
