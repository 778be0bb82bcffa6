// l2f-learner: trains TD3 on the transitions of any number of actors over DDS and broadcasts the
// policy; checkpoints periodically and on SIGINT/SIGTERM.
#include <CLI/CLI.hpp>
#include <iostream>

#include "l2f/cli.hpp"
#include "l2f/learner/process.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-learner: ingests transitions from any number of actors, trains TD3 at the paper's update ratio "
               "and publishes policies, metrics and checkpoints over DDS"};
  l2f::learner::LearnerProcessOptions o;
  int domain_id = -1;
  app.add_option("--config", o.config_path, "run configuration (Protobuf text format)")->check(CLI::ExistingFile);
  app.add_option("--run-dir", o.run_directory, "directory for checkpoints, policy.pb and checkpoint.pb")->required();
  app.add_flag("--resume", o.resume, "continue from run-dir/checkpoint.pb (or its newest periodic checkpoint)");
  app.add_option("--steps", o.total_steps, "environment steps to ingest in total (default: the config's total_steps)");
  app.add_option("--seed", o.seed, "seed of the networks and minibatch sampling");
  app.add_option("--workers", o.workers, "update threads (default 2; with --resume the stored count). The result "
                                         "depends on td3.update_shares, not on these, unless they are more")
      ->check(CLI::Range(1, 64));
  app.add_option("--domain-id", domain_id, "DDS domain id (default: the config's service.domain_id)")
      ->check(CLI::Range(0, 232));
  app.add_option("--log-level", o.log_level, "trace, debug, info, warn, error");
  L2F_CLI_PARSE(app, argc, argv);
  if (!o.resume && o.config_path.empty()) {
    std::cerr << "--config is required unless --resume\n";
    return l2f::cli::kUsageError;
  }
  if (domain_id >= 0) o.domain_id = static_cast<std::uint32_t>(domain_id);
  return l2f::learner::run_learner_process(o);
}
