// TD3 update throughput at the paper's network sizes and batch 256 (FACTS.md section 4) on a
// replay buffer filled with synthetic episodes. Prints one JSON line:
// {"batch_size": 256, "workers": W, "critic_updates_per_s": ..., "actor_updates_per_s": ...,
//  "critic_gflops": ..., "actor_gflops": ..., "sample_batch_us": ... (sampling one minibatch alone),
//  "critic_update_cpu_us": ..., "actor_update_cpu_us": ... (process CPU time per update),
//  "update_gflops": ... (both at the paper's 2:1 critic:actor ratio), "gemm_peak_gflops": ...
//  (Eigen float GEMM at the update's own shapes, one per worker thread at once, measured in the
//  same run), "gemm_peak_gflops_per_core": ..., "efficiency": update_gflops / gemm_peak_gflops}.
#include <CLI/CLI.hpp>

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <thread>
#include <vector>

#include "l2f/cli.hpp"
#include "l2f/environment.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/td3.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// CPU time of the whole process (all threads, spinning included) [s]: on a shared machine wall
// rates depend on the other load, this shows what the work itself costs.
double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// Episodes of 500 steps with random values: only the shapes matter for the arithmetic.
void fill(l2f::learner::ReplayBuffer& replay, std::size_t steps, l2f::Rng& rng) {
  l2f::learner::StepRecord record;
  std::uint64_t episode = 0;
  std::uint32_t t = 0;
  for (std::size_t i = 0; i < steps; ++i) {
    record.episode_id = episode;
    record.step_in_episode = t;
    for (auto& v : record.actor_state) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : record.critic_observation) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : record.action) v = static_cast<float>(rng.uniform(-1, 1));
    record.truncated = ++t == 500;
    record.next_actor_state = record.actor_state;
    record.next_critic_observation = record.critic_observation;
    replay.add(record);
    if (record.truncated) {
      ++episode;
      t = 0;
    }
  }
}

// The GEMM ceiling of the update: Eigen float products at the shapes a TD3 update multiplies
// (batch 256; forward W x, backward delta x^T and W^T delta of the actor's and critics' layers),
// timed in `threads` threads at once, each on matrices of its own. Returns GFLOP/s summed over
// the threads. The product shapes and their weights are those of one critic-plus-actor round,
// so the figure is the rate at which the update's own arithmetic could run if it were nothing
// but GEMM.
double gemm_peak_gflops(int threads, double seconds) {
  struct Shape {
    int m, k, n;
  };
  const int b = 256;
  // Forward (out x in) * (in x b), weight gradients (out x b) * (b x in), input gradients
  // (in x out) * (out x b), for 146-64-64-4 and 34-64-64-1.
  const std::vector<Shape> shapes{{64, 146, b}, {64, 64, b}, {4, 64, b},  {64, b, 146}, {64, b, 64}, {4, b, 64},
                                  {64, 64, b},  {64, 4, b},  {64, 34, b}, {1, 64, b},   {64, b, 34}, {1, b, 64},
                                  {64, 1, b}};
  double flop_per_round = 0;
  for (const auto& s : shapes) flop_per_round += 2.0 * s.m * s.k * s.n;
  std::atomic<bool> go{false};
  std::vector<double> rates(static_cast<std::size_t>(threads));
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      std::vector<Eigen::MatrixXf> a, x, y;
      for (const auto& s : shapes) {
        a.push_back(Eigen::MatrixXf::Random(s.m, s.k));
        x.push_back(Eigen::MatrixXf::Random(s.k, s.n));
        y.push_back(Eigen::MatrixXf::Zero(s.m, s.n));
      }
      while (!go.load()) std::this_thread::yield();
      const auto start = Clock::now();
      long rounds = 0;
      while (seconds_since(start) < seconds) {
        for (std::size_t i = 0; i < shapes.size(); ++i) y[i].noalias() = a[i] * x[i];
        ++rounds;
      }
      rates[static_cast<std::size_t>(t)] = double(rounds) * flop_per_round / seconds_since(start) * 1e-9 +
                                           0 * double(y[0](0, 0));
    });
  }
  go = true;
  for (auto& th : pool) th.join();
  double sum = 0;
  for (double r : rates) sum += r;
  return sum;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"TD3 update throughput at batch 256 with the paper's networks; prints one JSON line."};
  int workers = 2, critic_updates = 2000, actor_updates = 2000;
  std::size_t replay_steps = 1'000'000;
  app.add_option("--workers", workers, "Worker threads of the data-parallel update")->check(CLI::Range(1, 64));
  app.add_option("--critic-updates", critic_updates, "Timed critic updates")->check(CLI::PositiveNumber);
  app.add_option("--actor-updates", actor_updates, "Timed actor updates")->check(CLI::PositiveNumber);
  app.add_option("--replay-steps", replay_steps, "Synthetic steps in the replay buffer (the paper's run ends at 1M)")
      ->check(CLI::Range(std::size_t{1000}, std::size_t{10'000'000}));
  double gemm_seconds = 2.0;
  app.add_option("--gemm-seconds", gemm_seconds, "How long the GEMM ceiling is measured [s] (0: not measured)")
      ->check(CLI::NonNegativeNumber);
  L2F_CLI_PARSE(app, argc, argv);
  // Eigen's own threads would compete with the worker team and the GEMM ceiling's threads.
  Eigen::setNbThreads(1);

  const l2f::config::Td3Config td3;
  l2f::learner::ReplayBuffer replay(replay_steps);
  l2f::Rng rng(3);
  fill(replay, replay_steps, rng);
  l2f::learner::Td3 agent(td3, l2f::layout::kActorObservationSize, l2f::layout::kCriticObservationSize, 1, workers);
  for (int i = 0; i < 50; ++i) agent.update_critic(replay);
  for (int i = 0; i < 50; ++i) agent.update_actor(replay);

  // Minibatch sampling alone (part of both updates).
  l2f::learner::Batch batch;
  auto start = Clock::now();
  const int samples = 2000;
  for (int i = 0; i < samples; ++i) replay.sample(td3.batch_size(), rng, batch);
  const double sample_s = seconds_since(start);
  double checksum = batch.reward.sum();
  start = Clock::now();
  double cpu = process_cpu_s();
  for (int i = 0; i < critic_updates; ++i) checksum += agent.update_critic(replay).loss[0];
  const double critic_s = seconds_since(start), critic_cpu_s = process_cpu_s() - cpu;
  start = Clock::now();
  cpu = process_cpu_s();
  for (int i = 0; i < actor_updates; ++i) checksum += agent.update_actor(replay).loss;
  const double actor_s = seconds_since(start), actor_cpu_s = process_cpu_s() - cpu;

  // Multiply-adds per sample: forward W x, backward dW and (except the first layer) W^T delta.
  const double actor_macs = 146.0 * 64 + 64 * 64 + 64 * 4, critic_macs = 34.0 * 64 + 64 * 64 + 64;
  const double critic_flop = 2 * 256 * (actor_macs + 2 * critic_macs + 2 * (3 * critic_macs - 34 * 64));
  const double actor_flop = 2 * 256 * (3 * actor_macs - 146 * 64 + 3 * critic_macs - 30 * 64);
  const double critic_rate = critic_updates / critic_s, actor_rate = actor_updates / actor_s;
  // Two critic updates per actor update (FACTS section 4: every 10 and every 20 steps).
  const double update_gflops = (2 * critic_flop + actor_flop) / (2 / critic_rate + 1 / actor_rate) * 1e-9;
  const double peak_one = gemm_seconds > 0 ? gemm_peak_gflops(1, gemm_seconds) : 0;
  const double peak = gemm_seconds > 0 ? (workers == 1 ? peak_one : gemm_peak_gflops(workers, gemm_seconds)) : 0;
  std::printf(
      "{\"batch_size\": %u, \"workers\": %d, \"critic_updates_per_s\": %.1f, \"actor_updates_per_s\": %.1f, "
      "\"critic_gflops\": %.1f, \"actor_gflops\": %.1f, \"sample_batch_us\": %.1f, \"critic_update_cpu_us\": %.1f, "
      "\"actor_update_cpu_us\": %.1f, \"update_gflops\": %.1f, \"gemm_peak_gflops\": %.1f, "
      "\"gemm_peak_gflops_per_core\": %.1f, \"efficiency\": %.3f}\n",
      td3.batch_size(), workers, critic_rate, actor_rate, critic_rate * critic_flop * 1e-9,
      actor_rate * actor_flop * 1e-9, sample_s / samples * 1e6, critic_cpu_s / critic_updates * 1e6,
      actor_cpu_s / actor_updates * 1e6, update_gflops, peak, peak_one, peak > 0 ? update_gflops / peak : 0.0);
  if (checksum == 1234.5678) std::printf("%f\n", checksum);
  return 0;
}
