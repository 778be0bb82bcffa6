// The l2f-actor process (l2f/actor/process.hpp).
#include "l2f/actor/process.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <utility>
#include <vector>

#include "l2f/actor/actor.hpp"
#include "l2f/actor/dds_adapters.hpp"
#include "l2f/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/idl/reporter.hpp"

namespace l2f::actor {

int run_actor_process(const ActorProcessOptions& o, std::atomic<bool>& stop) {
  dds::Participant participant(o.domain_id);
  idl::ProcessReporter reporter(participant, "actor", std::to_string(o.actor_id));
  reporter.heartbeat("waiting_for_configuration", 0, 0, true);
  spdlog::info("waiting for the learner's run configuration (DDS domain {})", o.domain_id);
  const auto run = wait_for_run_configuration(participant, stop, [&] {
    reporter.heartbeat("waiting_for_configuration", 0, 0);
  });
  if (!run) return 0;
  const auto& config = run->run_config;
  spdlog::info("run {}: environment hash {:016x}", run->run_id, run->environment_hash);
  const auto parameters = environment_parameters<float>(config.environment());

  DdsTransitionAdder adder(participant, o.actor_id, config.service().transitions_per_batch(),
                           config.service().transition_steps_in_flight(), stop);
  adder.set_run(run->run_id, run->environment_hash);
  // TD3 acts with the online actor: the learner's behaviour policy (idl/policy.idl).
  DdsPolicySource policies(participant, parameters.actor_observation_size(), idl::PolicyStream::kBehaviour);
  policies.follow_run(*run);
  ActorOptions options;
  options.actor_id = o.actor_id;
  options.environments = o.environments;
  options.seed = o.seed;
  options.exploration_noise_std = static_cast<float>(config.td3().exploration_noise_std());
  options.first_episode_id = actor_episode_base();
  QuadrotorActor actor(parameters, options, &adder, &policies);
  std::uint64_t steps_done = 0;
  LearnerWatch learner_watch(participant);
  bool learner_finished = false;
  // Called while a write is held back: the learner has stopped taking data either because it
  // is busy or because the run is over.
  adder.on_blocked([&] {
    reporter.heartbeat("blocked", actor.policy_version(), steps_done);
    if (learner_watch.learner_finished()) {
      learner_finished = true;
      stop = true;
    }
  });

  spdlog::info("waiting for the first policy");
  if (!policies.wait_for_policy(stop, [&] { reporter.heartbeat("waiting_for_policy", 0, 0); })) return 0;
  // The exploration noise of the schedule at the training step of the policy flown
  // (td3.final_exploration_noise_fraction; constant by default).
  const auto follow_schedule = [&] {
    actor.set_exploration_noise_std(
        static_cast<float>(config::scheduled_exploration_noise_std(config.td3(), actor.policy_training_step())));
  };
  actor.update();
  follow_schedule();
  spdlog::info("acting with policy version {}", actor.policy_version());
  adder.set_policy_version(actor.policy_version());

  using Clock = std::chrono::steady_clock;
  const auto metrics_period = std::chrono::duration<double>(config.service().metrics_interval_s());
  auto last_metrics = Clock::now();
  // blocked_s is a share of this (the actor's own clock: it may start before the learner's).
  const auto loop_start = last_metrics;
  std::uint64_t steps_at_last_metrics = 0, step = 0;
  const auto envs = static_cast<std::uint64_t>(o.environments);
  // One metrics sample: what the actor did since the last one.
  auto publish_metrics = [&](Clock::time_point now, std::uint64_t total_steps) {
    const double dt = std::chrono::duration<double>(now - last_metrics).count();
    const auto stats = actor.take_statistics();
    std::vector<std::pair<std::string, double>> values{
        {"steps_per_s", dt > 0 ? static_cast<double>(total_steps - steps_at_last_metrics) / dt : 0.0},
        {"episodes", static_cast<double>(stats.episodes)},
        {"mean_episode_steps", stats.episodes ? stats.mean_episode_steps() : std::nan("")},
        {"terminated", static_cast<double>(stats.terminated)},
        {"truncated", static_cast<double>(stats.truncated)},
        {"policy_version", static_cast<double>(actor.policy_version())},
        {"policy_training_step", static_cast<double>(actor.policy_training_step())},
        {"exploration_noise_std", static_cast<double>(actor.exploration_noise_std())},
        {"batches_sent", static_cast<double>(adder.batches_sent())},
        {"blocked_s", adder.blocked_s()},
        {"running_s", std::chrono::duration<double>(now - loop_start).count()}};
    for (const Termination reason : kTerminationReasons)
      values.emplace_back(std::string("terminated_") + termination_name(reason),
                          static_cast<double>(stats.terminated_by_reason(reason)));
    for (const auto& [reason, count] : policies.rejections())
      values.emplace_back("policy_rejected_" + reason, static_cast<double>(count));
    reporter.publish_metrics(total_steps, values);
    spdlog::info("{} steps, {:.0f} steps/s, policy {}, {} episodes of mean length {:.1f}", total_steps,
                 values[0].second, actor.policy_version(), stats.episodes, stats.mean_episode_steps());
    last_metrics = now;
    steps_at_last_metrics = total_steps;
  };
  while (!stop && (o.max_steps == 0 || step < o.max_steps)) {
    if (step % 64 == 0 && learner_watch.learner_finished()) {
      learner_finished = true;
      break;
    }
    // A new version's steps go into batches of their own.
    if (actor.update()) {
      adder.set_policy_version(actor.policy_version());
      follow_schedule();
    }
    actor.step();
    ++step;
    steps_done = step * envs;
    // The clock every kClockStride steps (and at the first): two reads a step were 2.6 % of the
    // actor's samples in a paper run (perf; 0.3 % now), CPU the learner beside it needs.
    constexpr std::uint64_t kClockStride = 16;
    if (step % kClockStride == 1) {
      reporter.heartbeat("running", actor.policy_version(), steps_done);
      const auto now = Clock::now();
      if (now - last_metrics >= metrics_period) publish_metrics(now, steps_done);
    }
  }
  if (learner_finished)
    spdlog::info("the learner finished the run: stopping");
  else if (!adder.finish(std::chrono::seconds(5)))
    spdlog::warn("the learner did not acknowledge the last batches within 5 s: they may be lost");
  // The last sample: a run shorter than the metrics period is reported too.
  publish_metrics(Clock::now(), step * envs);
  reporter.heartbeat("stopped", actor.policy_version(), step * envs, true);
  spdlog::info("stopped after {} steps ({} batches sent, {} steps not sent)", step * envs, adder.batches_sent(),
               adder.unsent_steps());
  return 0;
}

}  // namespace l2f::actor
