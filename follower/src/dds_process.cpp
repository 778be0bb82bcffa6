// l2f-policy-follower's loop (l2f/follower/dds_follower.hpp): the policy arrives on a receiver
// thread while the control loop flies the simulator at 500 Hz, as on a flight controller.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <thread>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"
#include "l2f/follower/dds_follower.hpp"
#include "l2f/follower/flight.hpp"
#include "l2f/follower/snapshot.hpp"

namespace l2f::follower {
namespace {

using Clock = std::chrono::steady_clock;

// A hover start at the origin: motors at 0.5 and the history at 0, as the sampled starts of
// training (FACTS section 2).
void start_at_origin(QuadrotorEnvironment<float>& plant, Follower& follower) {
  QuadrotorState<float> s;
  s.motor_throttle.fill(0.5f);
  plant.reset_to(s, Disturbance<float>{});
  follower.reset_history(0.f);
}

}  // namespace

int run_policy_follower(const PolicyFollowerOptions& options, const std::atomic<bool>& stop) {
  FollowerOptions follower_options;
  follower_options.pinned_run = options.pinned_run;
  follower_options.pinned_version = options.pinned_version;
  Follower follower(follower_options);

  // The plant: the paper's airframe (config defaults) stepped at the control rate, with the
  // FACTS section 3 box as the crash test and no time limit.
  auto params = environment_parameters<float>(config::EnvironmentConfig{});
  params.dt_s = static_cast<float>(1.0 / follower_options.control_rate_hz);
  params.termination.error_integral_termination = false;
  params.termination.episode_step_limit = std::numeric_limits<std::uint32_t>::max();
  QuadrotorEnvironment<float> plant(params);
  start_at_origin(plant, follower);

  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<DdsPolicyFollower> receiver;
  std::atomic<bool> receiver_stop{false};
  std::thread receiver_thread;
  if (!options.policy_file.empty()) {
    if (const auto rejection = follower.offer(load_policy_file(options.policy_file))) {
      spdlog::error("{}: rejected ({}): {}", options.policy_file, rejection->reason, rejection->detail);
      return 1;
    }
    spdlog::info("flying {} (version {}, run {})", options.policy_file, follower.flying_version(),
                 follower.flying_run());
  } else {
    participant = std::make_unique<dds::Participant>(options.domain_id);
    receiver = std::make_unique<DdsPolicyFollower>(*participant, follower, options.id);
    receiver_thread = std::thread([&] {
      while (!receiver_stop.load() && !stop.load()) {
        receiver->poll();
        receiver->report();
        receiver->wait(std::chrono::milliseconds(100));
      }
      receiver->report(true);
    });
    spdlog::info("following {} on domain {}", idl::kPolicyTopic, options.domain_id);
  }

  const auto period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / follower_options.control_rate_hz));
  const auto ticks = options.duration_s > 0
                         ? static_cast<std::uint64_t>(std::llround(options.duration_s * follower_options.control_rate_hz))
                         : std::numeric_limits<std::uint64_t>::max();
  const auto print_every = static_cast<std::uint64_t>(
      std::max(1.0, std::round(options.print_interval_s * follower_options.control_rate_hz)));
  std::uint64_t flown = 0, crashes = 0;
  double squared_error_sum = 0;
  std::uint64_t error_samples = 0;
  auto next = Clock::now();
  for (std::uint64_t tick = 0; tick < ticks && !stop.load(); ++tick) {
    if (options.real_time) {
      next += period;
      std::this_thread::sleep_until(next);
    }
    MotorCommands commands;
    // No policy yet: the vehicle waits on the ground of the simulation (not stepped).
    if (follower.act(estimate(plant.state(), params, nullptr), Reference{}, commands)) {
      ++flown;
      const auto outcome = plant.step(commands.action);
      const auto& p = plant.state().position_m;
      const double e2 = double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2];
      squared_error_sum += e2;
      ++error_samples;
      if (outcome.terminated()) {
        ++crashes;
        spdlog::warn("crash ({}) at t = {:.2f} s: back to the origin", termination_name(outcome.termination),
                     double(tick) / follower_options.control_rate_hz);
        start_at_origin(plant, follower);
      }
    }
    if ((tick + 1) % print_every == 0) {
      const auto& p = plant.state().position_m;
      spdlog::info("t {:7.2f} s  policy version {}  position error {:.4f} m  (rms {:.4f} m, crashes {})",
                   double(tick + 1) / follower_options.control_rate_hz, follower.flying_version(),
                   std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]),
                   error_samples ? std::sqrt(squared_error_sum / double(error_samples)) : 0.0, crashes);
    }
  }
  receiver_stop = true;
  if (receiver_thread.joinable()) receiver_thread.join();
  spdlog::info("flew {} ticks with a policy, {} crashes, final policy version {}", flown, crashes,
               follower.flying_version());
  return flown > 0 ? 0 : 1;
}

}  // namespace l2f::follower
