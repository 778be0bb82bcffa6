// The simulator as the follower's plant (l2f/follower/flight.hpp).
#include "l2f/follower/flight.hpp"

#include <cmath>
#include <stdexcept>

#include "l2f/config.hpp"

namespace l2f::follower {

StateEstimate estimate(const QuadrotorState<float>& s, const EnvironmentParameters<float>& P, Rng* rng) {
  StateEstimate e{s.position_m, s.orientation, s.linear_velocity_mps, s.angular_velocity_radps};
  if (rng == nullptr) return e;
  float noise[layout::kActorStateSize];
  rng->fill_normal(noise, layout::kActorStateSize);
  for (int i = 0; i < 3; ++i) {
    e.position_m[i] += noise[layout::kPosition + i] * P.position_noise_std_m;
    e.linear_velocity_mps[i] += noise[layout::kLinearVelocity + i] * P.linear_velocity_noise_std_mps;
    e.angular_velocity_radps[i] += noise[layout::kAngularVelocity + i] * P.angular_velocity_noise_std_radps;
  }
  // q (x) (1, d/2): a rotation by d, which moves R's elements by about |d|.
  const float h = 0.5f * P.orientation_noise_std;
  const std::array<float, 4> d{1.f, h * noise[layout::kRotation], h * noise[layout::kRotation + 1],
                               h * noise[layout::kRotation + 2]};
  const auto& q = s.orientation;
  std::array<float, 4> r{q[0] * d[0] - q[1] * d[1] - q[2] * d[2] - q[3] * d[3],
                         q[0] * d[1] + q[1] * d[0] + q[2] * d[3] - q[3] * d[2],
                         q[0] * d[2] - q[1] * d[3] + q[2] * d[0] + q[3] * d[1],
                         q[0] * d[3] + q[1] * d[2] - q[2] * d[1] + q[3] * d[0]};
  const float n = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
  for (auto& c : r) c /= n;
  e.orientation = r;
  return e;
}

EvaluationResult evaluate_follower(const config::EnvironmentConfig& environment, const PolicyDescription& policy,
                                   const EvaluationOptions& options, const FollowerOptions& follower_options) {
  return evaluate_follower(evaluation_parameters<float>(environment), policy, options, follower_options);
}

EvaluationResult evaluate_follower(const EnvironmentParameters<float>& flown, const PolicyDescription& policy,
                                   const EvaluationOptions& options, const FollowerOptions& follower_options) {
  if (options.episodes < 1)
    throw std::invalid_argument("evaluate_follower: episodes = " + std::to_string(options.episodes) + ", must be >= 1");
  Follower follower(follower_options);
  if (const auto rejection = follower.offer(policy))
    throw std::invalid_argument("evaluate_follower: the policy is rejected (" + rejection->reason +
                                "): " + rejection->detail);
  const int ticks_per_slot = follower.history().ticks_per_slot();
  const std::uint32_t slots = flown.termination.episode_step_limit;
  EnvironmentParameters<float> P = flown;
  P.dt_s = static_cast<float>(1.0 / follower_options.control_rate_hz);
  P.termination.episode_step_limit = slots * static_cast<std::uint32_t>(ticks_per_slot);
  if (!options.disturbances) P.force_std_n = P.torque_xy_std_nm = P.torque_z_std_nm = 0;
  QuadrotorEnvironment<float> env(P);
  std::vector<EpisodeRecord> records(static_cast<std::size_t>(options.episodes));
  for (int i = 0; i < options.episodes; ++i) {
    Rng rng = Rng::derived(options.seed, static_cast<std::uint64_t>(i));
    env.reset(rng, true);
    follower.reset_history(0.f);
    EpisodeRecord& record = records[static_cast<std::size_t>(i)];
    record.position_m.reserve(slots);
    for (std::uint32_t tick = 0; tick < P.termination.episode_step_limit; ++tick) {
      // The stream draws the noise even when it is off, as evaluate_policy's (same starts).
      StateEstimate e = estimate(env.state(), P, &rng);
      if (!options.observation_noise) e = estimate(env.state(), P, nullptr);
      MotorCommands commands;
      follower.act(e, Reference{}, commands);
      const StepOutcome<float> outcome = env.step(commands.action);
      const bool slot_end = (tick + 1) % static_cast<std::uint32_t>(ticks_per_slot) == 0;
      if (slot_end || outcome.terminated()) {
        const auto& s = env.state();
        record.position_m.push_back(s.position_m);
        const auto& v = s.linear_velocity_mps;
        record.speed_mps.push_back(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
      }
      if (outcome.terminated()) {
        record.termination = outcome.termination;
        break;
      }
    }
  }
  return summarize_episodes(records, slots, options.record_trajectories);
}

}  // namespace l2f::follower
