// Simulator throughput on one core: raw RK4 step() calls per second and full environment steps
// (step, termination check, noisy actor observation) per second, in float as in training.
// Prints one JSON line: {"sim_steps_per_s": ..., "env_steps_per_s": ...}.
#include <array>
#include <chrono>
#include <cstdio>
#include <vector>

#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/environment.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-bench-sim: simulator throughput on one core (raw RK4 steps and full environment steps per "
               "second, float); prints one JSON line"};
  std::size_t sim_steps = 20'000'000, env_steps = 10'000'000;
  app.add_option("--sim-steps", sim_steps, "raw step() calls to time")->check(CLI::PositiveNumber);
  app.add_option("--env-steps", env_steps, "environment steps to time")->check(CLI::PositiveNumber);
  L2F_CLI_PARSE(app, argc, argv);
  using T = float;
  const auto params = l2f::environment_parameters<T>(l2f::config::EnvironmentConfig{});
  l2f::Rng rng(1);

  // Raw step(): a hovering vehicle with a small action wiggle, restarted when it drifts off.
  l2f::QuadrotorState<T> s;
  s.motor_throttle.fill(params.dynamics.hover_throttle());
  const l2f::Disturbance<T> d{};
  const T hover_action = T(2) * params.dynamics.hover_throttle() - T(1);
  std::array<std::array<T, 4>, 8> actions;
  for (std::size_t k = 0; k < actions.size(); ++k)
    for (int i = 0; i < 4; ++i) actions[k][i] = hover_action + T(0.01) * T(rng.uniform(-1, 1));
  double checksum = 0;
  auto start = Clock::now();
  for (std::size_t i = 0; i < sim_steps; ++i) {
    s = l2f::step(params.dynamics, d, s, actions[i & 7], params.dt_s);
    if ((i & 1023) == 1023) {
      checksum += s.position_m[2];
      s = l2f::QuadrotorState<T>{};
      s.motor_throttle.fill(params.dynamics.hover_throttle());
    }
  }
  const double sim_rate = static_cast<double>(sim_steps) / seconds_since(start);

  // Full environment steps with resets, as an actor runs them.
  l2f::QuadrotorEnvironment<T> env(params);
  env.reset(rng);
  std::vector<T> observation(static_cast<std::size_t>(params.actor_observation_size()));
  start = Clock::now();
  for (std::size_t i = 0; i < env_steps; ++i) {
    const auto outcome = env.step(actions[i & 7]);
    env.observe_actor(observation.data(), rng);
    if (outcome.done()) env.reset(rng);
    checksum += observation[2];
  }
  const double env_rate = static_cast<double>(env_steps) / seconds_since(start);
  std::printf("{\"sim_steps_per_s\": %.0f, \"env_steps_per_s\": %.0f}\n", sim_rate, env_rate);
  // Keeps the loops from being optimized away.
  if (checksum == 12345.678) std::printf("%f\n", checksum);
  return 0;
}
