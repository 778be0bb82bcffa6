// l2f-actor: flies N quadrotors with the newest policy from the learner and publishes their
// transitions. The environment configuration comes from the learner's run configuration topic.
#include <CLI/CLI.hpp>
#include <atomic>

#include "l2f/actor/process.hpp"
#include "l2f/cli.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-actor: steps quadrotors with the learner's newest policy (batched inference, exploration "
               "noise) and publishes their transitions over DDS"};
  l2f::actor::ActorProcessOptions options;
  std::string log_level = "info";
  app.add_option("--actor-id", options.actor_id, "this actor's id, unique in the run")->required();
  app.add_option("--envs", options.environments, "quadrotors stepped in lockstep")->check(CLI::Range(1, 4096));
  app.add_option("--seed", options.seed, "seed of initial states, disturbances, noise");
  app.add_option("--domain-id", options.domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  app.add_option("--max-steps", options.max_steps, "stop after this many steps per environment (0: until stopped)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  L2F_CLI_PARSE(app, argc, argv);

  l2f::ShutdownSignal shutdown;
  std::atomic<bool> stop{false};
  shutdown.on_request([&stop] { stop = true; });
  try {
    l2f::setup_logging("actor", std::to_string(options.actor_id), log_level);
    const int status = l2f::actor::run_actor_process(options, stop);
    l2f::log_process_resources();
    return status;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
