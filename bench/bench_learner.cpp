// TD3 update throughput at the paper's network sizes and batch 256 (FACTS.md section 4) on a
// replay buffer filled with synthetic episodes. Each of --repeats rounds times critic updates
// alone, actor updates on minibatches of their own, the paper run's own cycle (two critic
// updates, then an actor update on the second one's minibatch, as l2f-train and the learner run
// it by default) and the GEMM ceiling; the figures are medians over the rounds (a shared
// virtual machine moves single rounds by several per cent). Prints one JSON line:
// {"batch_size": 256, "workers": W, "repeats": R, "critic_updates_per_s": ...,
//  "actor_updates_per_s": ..., "critic_gflops": ..., "actor_gflops": ..., "sample_batch_us": ...
//  (sampling one minibatch alone), "critic_update_cpu_us": ..., "actor_update_cpu_us": ...
//  (process CPU time per update), "cycles_per_s": ..., "update_gflops": ... (the paper's cycle),
//  "update_gflops_fresh_actor_batch": ... (the 2:1 mix with a minibatch per actor update),
//  "gemm_peak_gflops": ... (Eigen float GEMM at the update's own shapes, one per worker thread at
//  once), "gemm_peak_gflops_per_core": ..., "kernel_peak_gflops": ... (the same products as
//  Mlp<float> computes them, with the dense kernel of l2f/nn/dense_kernel.hpp),
//  "kernel_peak_gflops_per_core": ..., "efficiency": update_gflops / the higher of the two peaks
//  (median of the rounds' ratios), "efficiency_min": ..., "efficiency_max": ...,
//  "efficiency_fresh_actor_batch": ..., "efficiency_eigen_peak": update_gflops / gemm_peak_gflops
//  (the ratio the learner issue first measured), "core_speed_ratio": ... (the slowest worker
//  thread's own rate over the fastest's in the higher ceiling's run: below about 0.9 the cores
//  run at unequal speeds, a shared host's doing, README performance), "efficiency_even_split":
//  update_gflops / (workers x the slowest thread's rate: what equal shares can reach on those
//  cores), "checkpoint_state_s": ... (the learner
//  service's periodic checkpoint of the full buffer: what its service thread spends taking the
//  state, median of the rounds), "checkpoint_write_s": ... (what its background writer spends
//  serializing and writing it, without fsync), "checkpoint_mb": ... (the file's size)}.
#include <CLI/CLI.hpp>

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <algorithm>
#include <thread>
#include <vector>

#include <unistd.h>

#include "l2f/cli.hpp"
#include "l2f/environment.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/nn/dense_kernel.hpp"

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

// The GEMM ceiling of the update: float products at the shapes a TD3 update multiplies (batch
// 256; forward W x, backward delta x^T and W^T delta of the actor's and critics' layers), timed
// in `threads` threads at once, each on matrices of its own. Returns GFLOP/s summed over the
// threads. The product shapes and their weights are those of one critic-plus-actor round, so the
// figure is the rate at which the update's own arithmetic could run if it were nothing but
// products. `kernel`: the products as l2f::nn::Mlp<float> computes them (the dense kernel where
// the result has at least dense::kMinimumRows rows, the weight gradients with their second
// operand read transposed in place as Mlp reads it; Eigen elsewhere); otherwise Eigen's GEMM
// for all (the ceiling the learner issue was measured against).
struct Ceiling {
  double gflops = 0;          // summed over the threads
  double slowest_gflops = 0;  // the slowest thread's own rate
  double fastest_gflops = 0;
};

Ceiling gemm_peak_gflops(int threads, double seconds, bool kernel) {
  constexpr int b = 256;
  struct Shape {
    int m, k, n;
    // A weight gradient (the inner dimension is the batch): its second operand is the layer
    // input (n x b), read transposed.
    bool weight_gradient() const { return k == b; }
  };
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
        x.push_back(s.weight_gradient() ? Eigen::MatrixXf::Random(s.n, s.k) : Eigen::MatrixXf::Random(s.k, s.n));
        y.push_back(Eigen::MatrixXf::Zero(s.m, s.n));
      }
      while (!go.load()) std::this_thread::yield();
      const auto start = Clock::now();
      long rounds = 0;
      while (seconds_since(start) < seconds) {
        for (std::size_t i = 0; i < shapes.size(); ++i) {
          const auto& s = shapes[i];
          const bool weight_gradient = s.weight_gradient();
          if (kernel && l2f::nn::dense::kAvailable && s.m >= l2f::nn::dense::kMinimumRows) {
            l2f::nn::dense::multiply(s.m, s.n, s.k, a[i].data(), s.m, x[i].data(), weight_gradient ? s.n : 1,
                                     weight_gradient ? 1 : s.k, nullptr, y[i].data(), s.m);
          } else if (weight_gradient) {
            y[i].noalias() = a[i] * x[i].transpose();
          } else {
            y[i].noalias() = a[i] * x[i];
          }
        }
        ++rounds;
      }
      rates[static_cast<std::size_t>(t)] = double(rounds) * flop_per_round / seconds_since(start) * 1e-9 +
                                           0 * double(y[0](0, 0));
    });
  }
  go = true;
  for (auto& th : pool) th.join();
  Ceiling c;
  for (double r : rates) c.gflops += r;
  c.slowest_gflops = *std::min_element(rates.begin(), rates.end());
  c.fastest_gflops = *std::max_element(rates.begin(), rates.end());
  return c;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"TD3 update throughput at batch 256 with the paper's networks; prints one JSON line."};
  int workers = 2, critic_updates = 2000, actor_updates = 2000, cycles = 1000, repeats = 3;
  std::size_t replay_steps = 1'000'000;
  app.add_option("--workers", workers, "Worker threads of the data-parallel update")->check(CLI::Range(1, 64));
  app.add_option("--critic-updates", critic_updates, "Timed critic updates per round")->check(CLI::PositiveNumber);
  app.add_option("--actor-updates", actor_updates, "Timed actor updates (own minibatch) per round")
      ->check(CLI::PositiveNumber);
  app.add_option("--cycles", cycles, "Timed paper cycles (2 critic updates + 1 actor update) per round")
      ->check(CLI::PositiveNumber);
  app.add_option("--repeats", repeats, "Rounds; the figures are their medians")->check(CLI::Range(1, 100));
  app.add_option("--replay-steps", replay_steps, "Synthetic steps in the replay buffer (the paper's run ends at 1M)")
      ->check(CLI::Range(std::size_t{1000}, std::size_t{10'000'000}));
  double gemm_seconds = 2.0;
  app.add_option("--gemm-seconds", gemm_seconds, "How long the GEMM ceiling is measured per round [s] (0: not measured)")
      ->check(CLI::NonNegativeNumber);
  int checkpoint_rounds = 3;
  app.add_option("--checkpoint-rounds", checkpoint_rounds,
                 "Rounds that also time taking a full checkpoint's state and writing it (0: not measured)")
      ->check(CLI::Range(0, 100));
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

  // Multiply-adds per sample: forward W x, backward dW and (except the first layer) W^T delta.
  const double actor_macs = 146.0 * 64 + 64 * 64 + 64 * 4, critic_macs = 34.0 * 64 + 64 * 64 + 64;
  const double critic_flop = 2 * 256 * (actor_macs + 2 * critic_macs + 2 * (3 * critic_macs - 34 * 64));
  const double actor_flop = 2 * 256 * (3 * actor_macs - 146 * 64 + 3 * critic_macs - 30 * 64);
  const double cycle_flop = 2 * critic_flop + actor_flop;

  std::vector<double> sample_us, critic_rate, actor_rate, critic_cpu_us, actor_cpu_us, cycle_rate, peak, peak_one,
      efficiency, efficiency_fresh, checkpoint_state_s, checkpoint_write_s, kernel_peak, kernel_peak_one,
      efficiency_eigen, core_speed_ratio, efficiency_even_split;
  double checkpoint_mb = 0;
  l2f::learner::Batch batch;
  double checksum = 0;
  for (int round = 0; round < repeats; ++round) {
    // Minibatch sampling alone (part of both updates).
    auto start = Clock::now();
    const int samples = 2000;
    for (int i = 0; i < samples; ++i) replay.sample(td3.batch_size(), rng, batch);
    sample_us.push_back(seconds_since(start) / samples * 1e6);
    checksum += batch.reward.sum();
    start = Clock::now();
    double cpu = process_cpu_s();
    for (int i = 0; i < critic_updates; ++i) checksum += agent.update_critic(replay).loss[0];
    critic_rate.push_back(critic_updates / seconds_since(start));
    critic_cpu_us.push_back((process_cpu_s() - cpu) / critic_updates * 1e6);
    start = Clock::now();
    cpu = process_cpu_s();
    for (int i = 0; i < actor_updates; ++i) checksum += agent.update_actor(replay).loss;
    actor_rate.push_back(actor_updates / seconds_since(start));
    actor_cpu_us.push_back((process_cpu_s() - cpu) / actor_updates * 1e6);
    start = Clock::now();
    for (int i = 0; i < cycles; ++i) {
      checksum += agent.update_critic(replay).loss[0];
      checksum += agent.update_critic(replay).loss[0];
      checksum += agent.update_actor_on_critic_batch().loss;
    }
    cycle_rate.push_back(cycles / seconds_since(start));
    const auto ceiling = [&](int threads, bool kernel) {
      return gemm_seconds > 0 ? gemm_peak_gflops(threads, gemm_seconds, kernel) : Ceiling{};
    };
    const Ceiling eigen_one = ceiling(1, false), eigen_all = workers == 1 ? eigen_one : ceiling(workers, false);
    const double one = eigen_one.gflops, all = eigen_all.gflops;
    const Ceiling kernel_ceiling = ceiling(workers, true);
    const double kernel_one = workers == 1 ? kernel_ceiling.gflops : ceiling(1, true).gflops,
                 kernel_all = kernel_ceiling.gflops;
    // The team splits each phase into equal shares, so on cores of unequal speed it runs at the
    // slowest one's pace: the ceiling such a split can reach is workers x the slowest thread.
    const Ceiling& faster = all > kernel_all ? eigen_all : kernel_ceiling;
    core_speed_ratio.push_back(faster.fastest_gflops > 0 ? faster.slowest_gflops / faster.fastest_gflops : 0.0);
    const double achieved = cycle_rate.back() * cycle_flop * 1e-9;
    efficiency_even_split.push_back(faster.slowest_gflops > 0 ? achieved / (workers * faster.slowest_gflops) : 0.0);
    peak_one.push_back(one);
    peak.push_back(all);
    kernel_peak_one.push_back(kernel_one);
    kernel_peak.push_back(kernel_all);
    // The ceiling is the faster of the two ways to multiply: the update is measured against the
    // best products this machine is known to run at its shapes.
    const double best = std::max(all, kernel_all);
    // Two critic updates per actor update (FACTS section 4: every 10 and every 20 steps).
    const double fresh = cycle_flop / (2 / critic_rate.back() + 1 / actor_rate.back()) * 1e-9;
    efficiency.push_back(best > 0 ? achieved / best : 0.0);
    efficiency_eigen.push_back(all > 0 ? achieved / all : 0.0);
    efficiency_fresh.push_back(best > 0 ? fresh / best : 0.0);
    if (checkpoint_rounds > round) {
      // What LearnerService does every checkpoint_interval_steps on its own thread (taking the
      // state), then what its background writer does (serializing and writing it; not durable
      // here: the disk's fsync is not the code's figure), learner/src/service.cpp.
      start = Clock::now();
      l2f::checkpoint::CheckpointHeader header;
      l2f::learner::save_td3(agent, header.mutable_td3());
      const auto state = l2f::learner::take_checkpoint_state(std::move(header), &replay);
      checkpoint_state_s.push_back(seconds_since(start));
      const auto path = std::filesystem::temp_directory_path() / ("l2f-bench-checkpoint-" + std::to_string(::getpid()));
      start = Clock::now();
      l2f::learner::write_checkpoint(path.string(), state, l2f::learner::CheckpointWriteOptions{false});
      checkpoint_write_s.push_back(seconds_since(start));
      checkpoint_mb = double(std::filesystem::file_size(path)) * 1e-6;
      std::filesystem::remove(path);
    }
  }
  const double critic = median(critic_rate), actor = median(actor_rate), cycle = median(cycle_rate);
  std::printf(
      "{\"batch_size\": %u, \"workers\": %d, \"repeats\": %d, \"critic_updates_per_s\": %.1f, "
      "\"actor_updates_per_s\": %.1f, \"critic_gflops\": %.1f, \"actor_gflops\": %.1f, \"sample_batch_us\": %.1f, "
      "\"critic_update_cpu_us\": %.1f, \"actor_update_cpu_us\": %.1f, \"cycles_per_s\": %.1f, "
      "\"update_gflops\": %.1f, \"update_gflops_fresh_actor_batch\": %.1f, \"gemm_peak_gflops\": %.1f, "
      "\"gemm_peak_gflops_per_core\": %.1f, \"kernel_peak_gflops\": %.1f, \"kernel_peak_gflops_per_core\": %.1f, "
      "\"efficiency\": %.3f, \"efficiency_min\": %.3f, "
      "\"efficiency_max\": %.3f, \"efficiency_fresh_actor_batch\": %.3f, \"efficiency_eigen_peak\": %.3f, "
      "\"core_speed_ratio\": %.3f, \"efficiency_even_split\": %.3f, "
      "\"checkpoint_state_s\": %.3f, "
      "\"checkpoint_write_s\": %.3f, \"checkpoint_mb\": %.1f}\n",
      td3.batch_size(), workers, repeats, critic, actor, critic * critic_flop * 1e-9, actor * actor_flop * 1e-9,
      median(sample_us), median(critic_cpu_us), median(actor_cpu_us), cycle, cycle * cycle_flop * 1e-9,
      cycle_flop / (2 / critic + 1 / actor) * 1e-9, median(peak), median(peak_one), median(kernel_peak),
      median(kernel_peak_one), median(efficiency), *std::min_element(efficiency.begin(), efficiency.end()),
      *std::max_element(efficiency.begin(), efficiency.end()), median(efficiency_fresh), median(efficiency_eigen),
      median(core_speed_ratio), median(efficiency_even_split),
      checkpoint_state_s.empty() ? 0.0 : median(checkpoint_state_s),
      checkpoint_write_s.empty() ? 0.0 : median(checkpoint_write_s), checkpoint_mb);
  if (checksum == 1234.5678) std::printf("%f\n", checksum);
  return 0;
}
