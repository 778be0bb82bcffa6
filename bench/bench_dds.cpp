// DDS figures on the loopback configuration (issue 4, "the bar"), each from a separate
// publishing process (fork) to this process:
//   transitions_per_s            steps ingested per second (received, decoded into replay records
//                                and added to a replay buffer) from one actor-like publisher
//                                sending batches of 64 steps as fast as back-pressure allows;
//   policy_latency_p50/p99_ms    the paper's actor (146 -> 64 -> 64 -> 4) from the learner-like
//                                publisher starting to publish (conversion included) to this
//                                process holding the decoded weights in per-layer matrices;
//   policy_latency_loaded_p99_ms the same while two busy processes load both cores.
// --secure DIR runs the same with DDS Security (credentials of deploy/security/make-credentials.sh
// --out DIR): the transitions publisher as the actor role and the receiver as the learner, the
// policy publisher as the learner and the receiver as the actor; run it with and without to get
// the cost of security (authentication, access control, encryption of every sample).
// Prints one JSON line on stdout; progress on stderr. Bounded in time and count; own domain ids.
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <Eigen/Core>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <thread>
#include <vector>

#include "l2f/cli.hpp"
#include "l2f/dds/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/learner/replay_buffer.hpp"

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace dds = l2f::dds;
namespace idl = l2f::idl;

constexpr std::size_t kStepsPerBatch = 64;
// The throughput figures' window: 256 batches in flight, as this benchmark measured before the
// service's window became service.transition_steps_in_flight.
constexpr std::uint32_t kStepsInFlight = 256 * kStepsPerBatch;
constexpr std::uint32_t kEpisodeSteps = 500;  // truncation limit (FACTS section 3)

Clock::duration seconds(double value) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(value));
}

struct Options {
  double transition_seconds = 3;  // publishing time limit of the throughput run [s]
  std::uint64_t max_transitions = 3'000'000;
  int policy_samples = 400;       // latency samples per condition (idle, loaded)
  int domain_id = 180;            // this and the next id
  std::string secure_directory;   // DDS Security credentials; empty: none
};

// The participants this process creates from now on use `role`'s credentials of the options'
// folder, appended to the network configuration in effect (Cyclone reads CYCLONEDDS_URI when it
// creates a domain, so each process and domain of the benchmark sets its own before).
void use_role(const Options& options, const char* role) {
  static const std::string network = l2f::dds::ensure_cyclonedds_uri();
  if (options.secure_directory.empty()) return;
  const std::string uri = network + ",file://" + options.secure_directory + "/" + role + "/security.xml";
  if (::setenv("CYCLONEDDS_URI", uri.c_str(), 1) != 0) std::abort();
}

// A byte pipe for pacing and "done" signals between the processes (poll() waits, no sleeping).
class Pipe {
 public:
  Pipe() {
    if (::pipe(fds_) != 0) std::abort();
  }
  void signal(char byte = 1) const {
    if (::write(fds_[1], &byte, 1) != 1) std::abort();
  }
  // The byte read, or -1 on timeout.
  int wait(std::chrono::milliseconds timeout) const {
    pollfd descriptor{fds_[0], POLLIN, 0};
    if (::poll(&descriptor, 1, static_cast<int>(timeout.count())) != 1) return -1;
    char byte = 0;
    return ::read(fds_[0], &byte, 1) == 1 ? byte : -1;
  }

 private:
  int fds_[2];
};

template <typename Body>
pid_t spawn(Body&& body) {
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  ::alarm(120);  // a publisher that hangs ends anyway
  int code = 1;
  try {
    code = body();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "bench child: %s\n", error.what());
  }
  std::fflush(nullptr);
  ::_exit(code);
}

int wait_for_exit(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

// Actor 0, environment 0: 500-step episodes ending in truncation, as a hovering actor sends them.
void fill_steps(std::uint64_t first_step, std::vector<l2f::learner::StepRecord>& steps) {
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const std::uint64_t global = first_step + i;
    auto& s = steps[i];
    s.episode_id = global / kEpisodeSteps;
    s.step_in_episode = static_cast<std::uint32_t>(global % kEpisodeSteps);
    s.truncated = s.step_in_episode == kEpisodeSteps - 1;
    for (std::size_t k = 0; k < s.actor_state.size(); ++k) s.actor_state[k] = 0.001f * static_cast<float>(k + i);
    for (std::size_t k = 0; k < s.critic_observation.size(); ++k) s.critic_observation[k] = 0.002f * static_cast<float>(k);
    s.action = {0.1f, -0.1f, 0.2f, -0.2f};
    s.next_actor_state = s.actor_state;
    s.next_critic_observation = s.critic_observation;
  }
}

// Publisher of the throughput run: batches until the count or time limit, then an empty batch
// that ends the stream.
int publish_transitions(const Options& options, const Pipe& done) {
  use_role(options, "actor");
  dds::Participant participant(options.domain_id);
  const dds::Topic topic = idl::transitions_topic(participant);
  const dds::Writer writer(participant, topic, idl::transitions_qos(kStepsPerBatch, kStepsInFlight));
  if (!writer.wait_for_readers(1, 20s)) return 3;
  dds::OwnedSample<l2f_wire_TransitionBatch> sample(l2f_wire_TransitionBatch_desc);
  std::vector<l2f::learner::StepRecord> steps(kStepsPerBatch);
  idl::TransitionBatchHeader header{"bench", 0, 0, 1, 0};
  const auto deadline = Clock::now() + seconds(options.transition_seconds);
  std::uint64_t sent = 0;
  while (sent < options.max_transitions && Clock::now() < deadline) {
    fill_steps(sent, steps);
    idl::to_wire(header, steps, *sample);
    while (!writer.try_write(sample.get())) {
      // Back-pressure: the reader is behind; try again (dds_write already waited).
    }
    ++header.batch_sequence_number;
    sent += kStepsPerBatch;
  }
  idl::to_wire(header, {}, *sample);
  writer.write(sample.get());
  if (!writer.wait_for_acknowledgments(20s)) return 4;
  return done.wait(30s) >= 0 ? 0 : 2;
}

struct ThroughputResult {
  double transitions_per_s = 0;
  std::uint64_t transitions = 0, gaps = 0, rejected = 0;
};

ThroughputResult ingest_transitions(const Options& options) {
  Pipe done;
  const pid_t publisher = spawn([&] { return publish_transitions(options, done); });
  ThroughputResult result;
  {
    use_role(options, "learner");
    dds::Participant participant(options.domain_id);
    const dds::Topic topic = idl::transitions_topic(participant);
    const dds::Reader reader(participant, topic, idl::transitions_qos(kStepsPerBatch, kStepsInFlight));
    const dds::ReadCondition data(reader);
    dds::WaitSet waitset(participant);
    waitset.attach(data, 1);
    // The paper's capacity (FACTS section 4); a longer run wraps around as a learner's does.
    l2f::learner::ReplayBuffer replay(1'000'000);
    idl::TransitionBatchHeader header;
    std::vector<l2f::learner::StepRecord> steps;
    std::uint64_t expected_sequence = 0;
    bool ended = false;
    Clock::time_point first{}, last{};
    const auto deadline = Clock::now() + 20s + seconds(options.transition_seconds);
    while (!ended && Clock::now() < deadline) {
      waitset.wait(deadline - Clock::now());
      reader.take_each<l2f_wire_TransitionBatch>([&](const l2f_wire_TransitionBatch& wire, const dds_sample_info_t&) {
        if (idl::from_wire(wire, header, steps)) {
          ++result.rejected;
          return;
        }
        if (header.batch_sequence_number != expected_sequence) ++result.gaps;
        expected_sequence = header.batch_sequence_number + 1;
        if (steps.empty()) {
          ended = true;
          return;
        }
        for (const auto& step : steps)
          if (!replay.add(step)) ++result.rejected;
        if (result.transitions == 0) first = Clock::now();
        result.transitions += steps.size();
        last = Clock::now();
      });
    }
    // The first batch's arrival starts the clock, so it is not counted in the rate.
    const double elapsed_s = std::chrono::duration<double>(last - first).count();
    if (result.transitions > kStepsPerBatch && elapsed_s > 0)
      result.transitions_per_s = static_cast<double>(result.transitions - kStepsPerBatch) / elapsed_s;
    done.signal();
  }
  if (wait_for_exit(publisher) != 0) std::fprintf(stderr, "transition publisher failed\n");
  return result;
}

// The paper's actor with fixed pseudo-random weights and its test vector.
l2f::policy::PolicySnapshot paper_actor(std::uint64_t version) {
  l2f::policy::PolicySnapshot s;
  std::mt19937 generator(7);
  std::uniform_real_distribution<float> uniform(-0.1f, 0.1f);
  s.set_run_id("bench");
  s.set_policy_version(version);
  const int sizes[] = {146, 64, 64, 4};
  for (int l = 0; l < 3; ++l) {
    auto* layer = s.add_layers();
    layer->set_input_size(sizes[l]);
    layer->set_output_size(sizes[l + 1]);
    layer->set_activation(l2f::policy::TANH);
    for (int i = 0; i < sizes[l] * sizes[l + 1]; ++i) layer->add_weights(uniform(generator));
    for (int i = 0; i < sizes[l + 1]; ++i) layer->add_biases(uniform(generator));
  }
  s.set_observation_size(146);
  for (int i = 0; i < 146; ++i) s.add_test_observation(uniform(generator));
  for (int i = 0; i < 4; ++i) s.add_test_action(0);
  return s;
}

// Publisher of the latency runs: one version at a time, the next after the receiver confirmed
// the previous one and a random 0.5-2.5 ms pause (so samples do not line up with any period).
int publish_policies(const Options& options, const Pipe& received, int count) {
  use_role(options, "learner");
  dds::Participant participant(options.domain_id + 1);
  const dds::Topic topic = idl::policy_topic(participant);
  const dds::Writer writer(participant, topic, idl::policy_qos());
  if (!writer.wait_for_readers(1, 20s)) return 3;
  dds::OwnedSample<l2f_msg_dds__PolicySnapshot_> sample(l2f_msg_dds__PolicySnapshot__desc);
  auto snapshot = paper_actor(1);
  std::mt19937 generator(3);
  std::uniform_int_distribution<int> pause_us(500, 2500);
  for (int version = 1; version <= count; ++version) {
    snapshot.set_policy_version(static_cast<std::uint64_t>(version));
    const dds_time_t publish_time = dds_time();
    idl::to_wire(snapshot, *sample);
    writer.write(sample.get(), publish_time);
    if (received.wait(5s) < 0) return 4;
    std::this_thread::sleep_for(std::chrono::microseconds(pause_us(generator)));
  }
  return 0;
}

// What an actor swaps in: per-layer weight matrices and bias vectors.
struct ActorWeights {
  std::vector<Eigen::MatrixXf> weights;  // (output x input) per layer
  std::vector<Eigen::VectorXf> biases;   // (output) per layer
};

void build_weights(const l2f::policy::PolicySnapshot& snapshot, ActorWeights& out) {
  out.weights.resize(static_cast<std::size_t>(snapshot.layers_size()));
  out.biases.resize(out.weights.size());
  for (int l = 0; l < snapshot.layers_size(); ++l) {
    const auto& layer = snapshot.layers(l);
    const auto rows = static_cast<Eigen::Index>(layer.output_size());
    const auto cols = static_cast<Eigen::Index>(layer.input_size());
    out.weights[static_cast<std::size_t>(l)] =
        Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(layer.weights().data(),
                                                                                                 rows, cols);
    out.biases[static_cast<std::size_t>(l)] = Eigen::Map<const Eigen::VectorXf>(layer.biases().data(), rows);
  }
}

double percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const auto index = static_cast<std::size_t>(std::ceil(fraction * static_cast<double>(values.size()))) - 1;
  return values[std::min(index, values.size() - 1)];
}

// Two processes spinning on arithmetic until killed: both cores busy, as a training learner.
std::vector<pid_t> start_load() {
  std::vector<pid_t> loaders;
  for (int i = 0; i < 2; ++i)
    loaders.push_back(spawn([] {
      volatile double sink = 1;
      for (;;) sink = std::sqrt(sink * 1.0000001 + 1.0);
      return 0;
    }));
  return loaders;
}

void stop_load(const std::vector<pid_t>& loaders) {
  for (const pid_t pid : loaders) ::kill(pid, SIGKILL);
  for (const pid_t pid : loaders) ::waitpid(pid, nullptr, 0);
}

struct LatencyResult {
  std::vector<double> idle_ms, loaded_ms;
  std::uint64_t rejected = 0;
};

LatencyResult measure_policy_latency(const Options& options) {
  constexpr int kWarmup = 10;  // per condition, not recorded (discovery, caches, load ramp-up)
  const int per_condition = kWarmup + options.policy_samples;
  Pipe received;
  const pid_t publisher = spawn([&] { return publish_policies(options, received, 2 * per_condition); });
  LatencyResult result;
  std::vector<pid_t> loaders;
  {
    use_role(options, "actor");
    dds::Participant participant(options.domain_id + 1);
    const dds::Topic topic = idl::policy_topic(participant);
    const dds::Reader reader(participant, topic, idl::policy_qos());
    const dds::ReadCondition data(reader);
    dds::WaitSet waitset(participant);
    waitset.attach(data, 1);
    l2f::policy::PolicySnapshot snapshot;
    ActorWeights weights;
    int seen = 0;
    const auto deadline = Clock::now() + 60s;
    while (seen < 2 * per_condition && Clock::now() < deadline) {
      waitset.wait(deadline - Clock::now());
      reader.take_each<l2f_msg_dds__PolicySnapshot_>(
          [&](const l2f_msg_dds__PolicySnapshot_& wire, const dds_sample_info_t& info) {
            if (idl::from_wire(wire, snapshot)) {
              ++result.rejected;
            } else {
              build_weights(snapshot, weights);
              const double latency_ms = static_cast<double>(dds_time() - info.source_timestamp) * 1e-6;
              const int index = seen % per_condition;
              if (index >= kWarmup) (seen < per_condition ? result.idle_ms : result.loaded_ms).push_back(latency_ms);
            }
            ++seen;
            if (seen == per_condition) {
              loaders = start_load();
              std::fprintf(stderr, "policy latency: idle done, loading both cores\n");
            }
            received.signal();
          });
    }
    // The weights are usable: one forward pass of the test observation.
    Eigen::VectorXf x = Eigen::Map<const Eigen::VectorXf>(snapshot.test_observation().data(), 146);
    for (std::size_t l = 0; l < weights.weights.size(); ++l) x = (weights.weights[l] * x + weights.biases[l]).array().tanh();
    if (!x.allFinite()) std::fprintf(stderr, "decoded weights give a non-finite action\n");
  }
  stop_load(loaders);
  if (wait_for_exit(publisher) != 0) std::fprintf(stderr, "policy publisher failed\n");
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  CLI::App app{"l2f-bench-dds: transitions/s and policy delivery latency over the loopback DDS configuration"};
  app.add_option("--transition-seconds", options.transition_seconds, "publishing time limit of the throughput run [s]")
      ->check(CLI::Range(0.1, 60.0));
  app.add_option("--max-transitions", options.max_transitions, "steps published at most in the throughput run")
      ->check(CLI::Range(std::uint64_t{1000}, std::uint64_t{100'000'000}));
  app.add_option("--policy-samples", options.policy_samples, "latency samples per condition (idle, loaded)")
      ->check(CLI::Range(10, 100000));
  app.add_option("--domain", options.domain_id, "DDS domain id (this and the next one are used)")
      ->check(CLI::Range(0, 229));
  app.add_option("--secure", options.secure_directory,
                 "DDS Security credentials folder (deploy/security/make-credentials.sh --out DIR)")
      ->check(CLI::ExistingDirectory);
  L2F_CLI_PARSE(app, argc, argv);
  if (!options.secure_directory.empty()) {
    options.secure_directory = std::filesystem::absolute(options.secure_directory).lexically_normal().string();
    for (const char* role : {"actor", "learner"})
      if (!std::filesystem::is_regular_file(options.secure_directory + "/" + role + "/security.xml")) {
        std::fprintf(stderr, "--secure: %s has no %s/security.xml\n", options.secure_directory.c_str(), role);
        return 2;
      }
  }

  std::fprintf(stderr, "transitions: one publisher, batches of %zu steps, up to %.1f s\n", kStepsPerBatch,
               options.transition_seconds);
  const auto throughput = ingest_transitions(options);
  std::fprintf(stderr, "transitions: %llu ingested, %llu sequence gaps, %llu rejected, %.0f /s\n",
               static_cast<unsigned long long>(throughput.transitions),
               static_cast<unsigned long long>(throughput.gaps), static_cast<unsigned long long>(throughput.rejected),
               throughput.transitions_per_s);

  std::fprintf(stderr, "policy latency: %d samples idle, %d loaded\n", options.policy_samples, options.policy_samples);
  const auto latency = measure_policy_latency(options);
  std::fprintf(stderr, "policy latency: %zu idle, %zu loaded samples, %llu rejected; idle max %.3f ms, loaded max %.3f ms\n",
               latency.idle_ms.size(), latency.loaded_ms.size(), static_cast<unsigned long long>(latency.rejected),
               percentile(latency.idle_ms, 1.0), percentile(latency.loaded_ms, 1.0));

  std::printf(
      "{\"secure\": %s, \"transitions_per_s\": %.0f, \"policy_latency_p50_ms\": %.4f, "
      "\"policy_latency_p99_ms\": %.4f, \"policy_latency_loaded_p99_ms\": %.4f}\n",
      options.secure_directory.empty() ? "false" : "true", throughput.transitions_per_s, percentile(latency.idle_ms, 0.5), percentile(latency.idle_ms, 0.99),
      percentile(latency.loaded_ms, 0.99));
  return throughput.gaps == 0 && throughput.rejected == 0 && latency.rejected == 0 ? 0 : 1;
}
