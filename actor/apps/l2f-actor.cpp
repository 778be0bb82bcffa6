// l2f-actor: flies N quadrotors with the newest policy from the learner and publishes their
// transitions. The environment configuration comes from the learner's run configuration topic.
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>

#include "l2f/cli.hpp"
#include "l2f/actor/actor.hpp"
#include "l2f/actor/dds_adapters.hpp"
#include "l2f/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/idl/reporter.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-actor: steps quadrotors with the learner's newest policy (batched inference, exploration "
               "noise) and publishes their transitions over DDS"};
  unsigned actor_id = 0, domain_id = 0;
  int envs = 1;
  std::uint64_t seed = 0, max_steps = 0;
  std::string log_level = "info";
  app.add_option("--actor-id", actor_id, "this actor's id, unique in the run")->required();
  app.add_option("--envs", envs, "quadrotors stepped in lockstep")->check(CLI::Range(1, 4096));
  app.add_option("--seed", seed, "seed of initial states, disturbances, noise");
  app.add_option("--domain-id", domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  app.add_option("--max-steps", max_steps, "stop after this many steps per environment (0: until stopped)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  L2F_CLI_PARSE(app, argc, argv);

  l2f::ShutdownSignal shutdown;
  std::atomic<bool> stop{false};
  shutdown.on_request([&stop] { stop = true; });
  try {
    l2f::setup_logging("actor", std::to_string(actor_id), log_level);
    l2f::dds::Participant participant(domain_id);
    l2f::idl::ProcessReporter reporter(participant, "actor", std::to_string(actor_id));
    reporter.heartbeat("waiting_for_configuration", 0, 0, true);
    spdlog::info("waiting for the learner's run configuration (DDS domain {})", domain_id);
    const auto run = l2f::actor::wait_for_run_configuration(participant, stop, [&] {
      reporter.heartbeat("waiting_for_configuration", 0, 0);
    });
    if (!run) return 0;
    const auto& config = run->run_config;
    spdlog::info("run {}: environment hash {:016x}", run->run_id, run->environment_hash);
    const auto parameters = l2f::environment_parameters<float>(config.environment());

    l2f::actor::DdsTransitionAdder adder(participant, actor_id, config.service().transitions_per_batch(), stop);
    adder.set_run(run->run_id, run->environment_hash);
    l2f::actor::ActorOptions options;
    options.actor_id = actor_id;
    options.environments = envs;
    options.seed = seed;
    options.exploration_noise_std = static_cast<float>(config.td3().exploration_noise_std());
    options.first_episode_id = l2f::actor::actor_episode_base();
    l2f::actor::QuadrotorActor actor(parameters, options, adder);
    std::uint64_t policy_in_use = 0, steps_done = 0;
    l2f::actor::LearnerWatch learner_watch(participant);
    bool learner_finished = false;
    // Called while a write is held back: the learner has stopped taking data either because it
    // is busy or because the run is over.
    adder.on_blocked([&] {
      reporter.heartbeat("blocked", policy_in_use, steps_done);
      if (learner_watch.learner_finished()) {
        learner_finished = true;
        stop = true;
      }
    });

    l2f::actor::DdsPolicySource policies(participant, parameters.actor_observation_size());
    policies.follow_run(*run);
    spdlog::info("waiting for the first policy");
    auto policy = policies.wait_for_policy(stop, [&] { reporter.heartbeat("waiting_for_policy", 0, 0); });
    if (!policy) return 0;
    spdlog::info("acting with policy version {}", policy->version);
    adder.set_policy_version(policy->version);
    actor.set_policy(policy);

    using Clock = std::chrono::steady_clock;
    const auto metrics_period = std::chrono::duration<double>(config.service().metrics_interval_s());
    auto last_metrics = Clock::now();
    std::uint64_t steps_at_last_metrics = 0, step = 0;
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
          {"policy_version", static_cast<double>(policy->version)},
          {"batches_sent", static_cast<double>(adder.batches_sent())},
          {"blocked_s", adder.blocked_s()}};
      for (const auto& [reason, count] : policies.rejections())
        values.emplace_back("policy_rejected_" + reason, static_cast<double>(count));
      reporter.publish_metrics(total_steps, values);
      spdlog::info("{} steps, {:.0f} steps/s, policy {}, {} episodes of mean length {:.1f}", total_steps,
                   values[0].second, policy->version, stats.episodes, stats.mean_episode_steps());
      last_metrics = now;
      steps_at_last_metrics = total_steps;
    };
    while (!stop && (max_steps == 0 || step < max_steps)) {
      if (step % 64 == 0 && learner_watch.learner_finished()) {
        learner_finished = true;
        break;
      }
      const auto newest = policies.latest();
      if (newest != policy) {
        policy = newest;
        adder.set_policy_version(policy->version);
        actor.set_policy(policy);
      }
      actor.step();
      ++step;
      const std::uint64_t total_steps = step * static_cast<std::uint64_t>(envs);
      policy_in_use = policy->version;
      steps_done = total_steps;
      reporter.heartbeat("running", policy->version, total_steps);
      const auto now = Clock::now();
      if (now - last_metrics >= metrics_period) publish_metrics(now, total_steps);
    }
    if (learner_finished)
      spdlog::info("the learner finished the run: stopping");
    else if (!adder.finish(std::chrono::seconds(5)))
      spdlog::warn("the learner did not acknowledge the last batches within 5 s: they may be lost");
    // The last sample: a run shorter than the metrics period is reported too.
    publish_metrics(Clock::now(), step * static_cast<std::uint64_t>(envs));
    reporter.heartbeat("stopped", policy->version, step * static_cast<std::uint64_t>(envs), true);
    spdlog::info("stopped after {} steps ({} batches sent, {} steps not sent)", step * static_cast<std::uint64_t>(envs),
                 adder.batches_sent(), adder.unsent_steps());
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
