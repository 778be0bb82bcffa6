// Cost of one call of the C inference function l2f-export writes (l2f_policy_act of
// `l2f-export --format c-header`), on a real policy (tests/data/follower/precise-seed0.pb, the
// header generated at build time and compiled as C99 in bench_export_c.c), beside the C++
// follower on the same policy: its inference alone (CompiledPolicy::forward, the same work as
// the C call) and its whole control tick (Follower::act: observation, inference, PWM, history).
//
// Every call is timed on its own with the wall clock, and in batches of 32 calls with the thread's
// CPU time (what other load on a shared machine does not inflate, though a preemption's cache
// misses still show); the three functions take turns in rounds, so a change in the machine's load
// falls on all of them. The observations are those the follower builds for 1,024 varied states
// near hover (positions, attitudes, velocities, rates, and the action history they leave), cycled
// through. The timers' own cost, measured around an empty call, is printed as timer_*; it is not
// subtracted. Prints one JSON line (times in microseconds per call, median and 99th percentile:
// over single calls for the wall clock, over the batches' per-call means for CPU time).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include "l2f/cli.hpp"
#include "l2f/follower/follower.hpp"
#include "l2f/follower/snapshot.hpp"

extern "C" {
void l2f_bench_exported_act(const float* observation, float* action);
int l2f_bench_exported_self_test(void);
unsigned long l2f_bench_exported_checksum(void);
int l2f_bench_exported_observation_size(void);
}

namespace {

using Clock = std::chrono::steady_clock;
namespace follower = l2f::follower;

std::int64_t thread_cpu_ns() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return std::int64_t{t.tv_sec} * 1'000'000'000 + t.tv_nsec;
}

struct Samples {
  std::vector<double> cpu_us, wall_us;
};

// Times `call(i)` for i in [first, first + count): the wall clock around every call; the thread's
// CPU time around batches of kCpuBatch calls, per call the batch's time divided by its calls
// (reading it is a system call of about a microsecond here, as much as a fifth of the call).
constexpr std::size_t kCpuBatch = 32;
template <typename Call>
void time_calls(std::size_t first, std::size_t count, Samples& samples, Call&& call) {
  for (std::size_t batch = first; batch < first + count; batch += kCpuBatch) {
    const std::size_t end = std::min(batch + kCpuBatch, first + count);
    const std::int64_t cpu0 = thread_cpu_ns();
    for (std::size_t i = batch; i < end; ++i) {
      const auto wall0 = Clock::now();
      call(i);
      const auto wall1 = Clock::now();
      samples.wall_us.push_back(std::chrono::duration<double, std::micro>(wall1 - wall0).count());
    }
    const std::int64_t cpu1 = thread_cpu_ns();
    samples.cpu_us.push_back(1e-3 * static_cast<double>(cpu1 - cpu0) / static_cast<double>(end - batch));
  }
}

double quantile(std::vector<double> values, double q) {
  const auto at = static_cast<std::size_t>(std::min<double>(static_cast<double>(values.size() - 1),
                                                            std::floor(q * static_cast<double>(values.size()))));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(at), values.end());
  return values[at];
}

std::string figures(const char* name, const Samples& s) {
  char line[512];
  std::snprintf(line, sizeof line,
                "\"%s_cpu_median_us\": %.3f, \"%s_cpu_p99_us\": %.3f, \"%s_wall_median_us\": %.3f, "
                "\"%s_wall_p99_us\": %.3f",
                name, quantile(s.cpu_us, 0.5), name, quantile(s.cpu_us, 0.99), name, quantile(s.wall_us, 0.5), name,
                quantile(s.wall_us, 0.99));
  return line;
}

// States near hover, as a flight controller's estimator reports them between crashes of a
// learning policy: positions within the observation's clip, tilts up to 30 degrees.
std::vector<follower::StateEstimate> varied_states(std::size_t count) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unit(-1.f, 1.f);
  std::vector<follower::StateEstimate> states(count);
  for (auto& s : states) {
    for (int a = 0; a < 3; ++a) {
      s.position_m[a] = 0.5f * unit(rng);
      s.linear_velocity_mps[a] = 1.f * unit(rng);
      s.angular_velocity_radps[a] = 2.f * unit(rng);
    }
    std::array<float, 3> axis{unit(rng), unit(rng), unit(rng)};
    const float norm = std::max(1e-6f, std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]));
    const float half = 0.5f * 0.52f * (0.5f * (unit(rng) + 1.f));
    s.orientation = {std::cos(half), std::sin(half) * axis[0] / norm, std::sin(half) * axis[1] / norm,
                     std::sin(half) * axis[2] / norm};
  }
  return states;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-bench-export-c: time of one call of the C inference function l2f-export writes (C99 header of "
               "tests/data/follower/precise-seed0.pb, generated at build time) beside the C++ follower's inference "
               "and control tick on the same policy; thread CPU time and wall clock per call, median and p99; prints "
               "one JSON line"};
  std::size_t calls = 200'000;
  std::size_t rounds = 20;
  app.add_option("--calls", calls, "timed calls of each function")->check(CLI::PositiveNumber);
  app.add_option("--rounds", rounds, "turns the functions take (calls / rounds each)")->check(CLI::PositiveNumber);
  L2F_CLI_PARSE(app, argc, argv);

  const follower::PolicyDescription policy = follower::load_policy_file(L2F_BENCH_POLICY);
  if (policy.checksum_crc32 != l2f_bench_exported_checksum()) {
    std::fprintf(stderr, "the generated header (CRC-32 0x%08lX) is not of %s (0x%08X): rebuild\n",
                 l2f_bench_exported_checksum(), L2F_BENCH_POLICY, policy.checksum_crc32);
    return 1;
  }
  if (l2f_bench_exported_self_test() != 1) {
    std::fprintf(stderr, "the exported header fails its own self-test\n");
    return 1;
  }
  follower::Follower tick;
  if (const auto rejection = tick.offer(policy)) {
    std::fprintf(stderr, "%s is rejected (%s): %s\n", L2F_BENCH_POLICY, rejection->reason.c_str(),
                 rejection->detail.c_str());
    return 1;
  }
  const follower::CompiledPolicy compiled(policy);

  // The observations the follower builds for the states, the history advancing with its outputs.
  const auto states = varied_states(1024);
  const auto size = static_cast<std::size_t>(l2f_bench_exported_observation_size());
  std::vector<float> observations(states.size() * size);
  follower::MotorCommands commands;
  for (std::size_t k = 0; k < states.size(); ++k) {
    tick.act(states[k], {}, commands);
    std::copy_n(tick.last_observation(), size, observations.begin() + static_cast<std::ptrdiff_t>(k * size));
  }
  // Both implementations on every observation: the figures compare the same computation.
  double max_difference = 0;
  follower::CompiledPolicy::Workspace workspace;
  for (std::size_t k = 0; k < states.size(); ++k) {
    float c[4], cpp[4];
    l2f_bench_exported_act(&observations[k * size], c);
    compiled.forward(&observations[k * size], cpp, workspace);
    for (int i = 0; i < 4; ++i) max_difference = std::max(max_difference, std::abs(double(c[i]) - double(cpp[i])));
  }

  const std::size_t mask = states.size() - 1;
  volatile float sink = 0;
  float action[4];
  const auto c_act = [&](std::size_t i) {
    l2f_bench_exported_act(&observations[(i & mask) * size], action);
    sink = sink + action[i & 3];
  };
  const auto cpp_forward = [&](std::size_t i) {
    compiled.forward(&observations[(i & mask) * size], action, workspace);
    sink = sink + action[i & 3];
  };
  const auto follower_act = [&](std::size_t i) {
    tick.act(states[i & mask], {}, commands);
    sink = sink + commands.action[i & 3];
  };
  const auto nothing = [&](std::size_t i) { sink = sink + static_cast<float>(i & 1); };
  // Warm-up: caches, branch predictors and the CPU's clock.
  Samples discard;
  for (int k = 0; k < 3; ++k) {
    time_calls(0, 5000, discard, c_act);
    time_calls(0, 5000, discard, cpp_forward);
    time_calls(0, 5000, discard, follower_act);
  }
  Samples c, cpp, act, timer;
  const std::size_t per_round = std::max<std::size_t>(1, calls / rounds);
  for (std::size_t first = 0; first < calls; first += per_round) {
    const std::size_t n = std::min(per_round, calls - first);
    time_calls(first, n, c, c_act);
    time_calls(first, n, cpp, cpp_forward);
    time_calls(first, n, act, follower_act);
    time_calls(first, n, timer, nothing);
  }
  std::printf("{\"policy\": \"precise-seed0.pb\", \"calls\": %zu, %s, %s, %s, %s, \"max_abs_c_minus_cpp\": %.3g}\n",
              calls, figures("c_act", c).c_str(), figures("cpp_forward", cpp).c_str(),
              figures("follower_act", act).c_str(), figures("timer", timer).c_str(), max_difference);
  return 0;
}
