// Cost of one control tick of the policy follower (l2f/follower/follower.hpp) on one core: act()
// with the paper's actor (146 -> 64 -> 64 -> 4, tanh), i.e. observation, inference, PWM and the
// history update, as a flight controller runs it at 500 Hz (FACTS section 7). The target is at
// most 5 us per call. Prints one JSON line: {"act_us": ..., "act_wall_us": ..., "calls": ...}:
// act_us from the thread's CPU time (what a shared machine's other load does not inflate),
// act_wall_us from the wall clock.
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>

#include "l2f/cli.hpp"
#include "l2f/follower/follower.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// The paper's actor with fixed pseudo-random weights of the initialization's scale.
l2f::follower::PolicyDescription paper_actor() {
  using namespace l2f::follower;
  PolicyDescription p;
  p.run_id = "bench";
  p.policy_version = 1;
  p.observation_layout = kObservationLayout;
  p.observation_size = kObservationSize;
  const std::uint32_t sizes[4] = {kObservationSize, 64, 64, kActionSize};
  for (int l = 0; l < 3; ++l) {
    Layer layer;
    layer.input_size = sizes[l];
    layer.output_size = sizes[l + 1];
    const float scale = 1.f / std::sqrt(static_cast<float>(layer.input_size));
    for (std::size_t i = 0; i < std::size_t{layer.input_size} * layer.output_size; ++i)
      layer.weights.push_back(scale * std::sin(1.7f * static_cast<float>(i) + static_cast<float>(l)));
    for (std::uint32_t o = 0; o < layer.output_size; ++o) layer.biases.push_back(0.1f * scale * std::cos(float(o)));
    p.layers.push_back(layer);
  }
  p.test_observation.assign(kObservationSize, 0.05f);
  p.test_action.resize(kActionSize);
  CompiledPolicy::Workspace ws;
  CompiledPolicy(p).forward(p.test_observation.data(), p.test_action.data(), ws);
  p.checksum_crc32 = compute_checksum(p);
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-bench-follower: time of one policy-follower control tick (act() of the paper's actor: "
               "observation, inference, PWM, history) on one core; prints one JSON line"};
  std::size_t calls = 1'000'000;
  app.add_option("--calls", calls, "act() calls to time")->check(CLI::PositiveNumber);
  L2F_CLI_PARSE(app, argc, argv);
  l2f::follower::Follower follower;
  if (const auto rejection = follower.offer(paper_actor())) {
    std::fprintf(stderr, "the benchmark's policy is rejected (%s): %s\n", rejection->reason.c_str(),
                 rejection->detail.c_str());
    return 1;
  }
  l2f::follower::StateEstimate state;
  l2f::follower::MotorCommands commands;
  double checksum = 0;
  // Warm-up, then the timed calls with a state that changes a little every call.
  for (int i = 0; i < 10000; ++i) follower.act(state, {}, commands);
  const auto start = Clock::now();
  const double cpu_start = thread_cpu_s();
  for (std::size_t i = 0; i < calls; ++i) {
    state.position_m[0] = 0.001f * static_cast<float>(i & 255);
    follower.act(state, {}, commands);
    checksum += commands.pwm[i & 3];
  }
  const double cpu_seconds = thread_cpu_s() - cpu_start;
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const auto n = static_cast<double>(calls);
  std::printf("{\"act_us\": %.3f, \"act_wall_us\": %.3f, \"calls\": %zu}\n", 1e6 * cpu_seconds / n,
              1e6 * seconds / n, calls);
  if (checksum == 12345.678) std::printf("%f\n", checksum);
  return 0;
}
