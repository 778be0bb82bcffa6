// l2f-train: the single-process trainer (one environment, the paper's loop, no DDS). Writes
// DIR/policy.pb, DIR/checkpoint.pb, DIR/curve.jsonl and DIR/curve.csv (l2f/learner/curve.hpp), shows the
// progress line (l2f/learner/progress.hpp), evaluates the final policy (FACTS.md
// section 9) and prints one JSON line (l2f/learner/train_command.hpp).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "l2f/cli.hpp"
#include "l2f/learner/train_command.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-train: trains a quadrotor hover policy with TD3 from the constant reward in one process "
               "(FACTS.md section 4), writes DIR/policy.pb, DIR/checkpoint.pb, DIR/curve.jsonl and DIR/curve.csv, "
               "shows a progress line with ETA on stderr, and prints the final evaluation (FACTS.md section 9) as "
               "one JSON line"};
  l2f::learner::TrainCommand c;
  std::string log_level = "info";
  std::uint64_t interval = 0;
  bool no_replay = false, no_eval = false, no_fsync = false, fresh_actor_batch = false, online = false;
  app.add_option("--config", c.config_path, "run config (text proto, e.g. deploy/configs/paper.textproto)");
  app.add_option("--seed", c.seed, "training seed (networks, environment, exploration)");
  app.add_option("--steps", c.steps, "total environment steps (with --resume: the total, not the remainder); "
                                     "default: the config's total_steps");
  app.add_option("--out", c.out_directory, "output directory")->required();
  app.add_option("--resume", c.resume_path, "continue from this checkpoint (its config, seed and workers)");
  app.add_option("--workers", c.workers, "threads of each TD3 update (default 2; with --resume the stored count); "
                                         "the result depends on td3.update_shares (2), not on the threads, unless "
                                         "they are more than the shares")->check(CLI::Range(1, 64));
  auto* interval_option = app.add_option("--checkpoint-interval", interval,
                                         "periodic checkpoints every N steps into DIR/checkpoints (0: none); "
                                         "default: the config's service.checkpoint_interval_steps");
  app.add_flag("--no-replay-in-checkpoint", no_replay, "leave the replay buffer out of checkpoints");
  app.add_flag("--no-fsync", no_fsync, "do not fsync checkpoints (safe against killed processes, not power loss)");
  app.add_flag("--no-eval", no_eval, "skip the final evaluation");
  app.add_flag("--fresh-actor-batch", fresh_actor_batch,
               "sample a minibatch of its own for every actor update (default: reuse the critic update's)");
  app.add_flag("--deploy-online-actor", online,
               "snapshot and evaluate the online actor (default: the Polyak-averaged actor target)");
  app.add_option("--keep-best-every", c.keep_best_every_steps,
                 "every N steps evaluate the deployed policy on the validation starts and keep the best in "
                 "DIR/best_policy.pb; at the end choose between it and the last policy and test the chosen one on "
                 "the FACTS 9 test starts (DIR/eval.json), the same code as deploy/train.sh (0: off, the last "
                 "policy only; 20000 is the service's live cadence)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off");
  L2F_CLI_PARSE(app, argc, argv);
  if (interval_option->count() > 0) c.checkpoint_interval_steps = interval;
  c.checkpoint_replay = !no_replay;
  c.durable_checkpoints = !no_fsync;
  c.evaluate = !no_eval;
  c.reuse_critic_batch = !fresh_actor_batch;
  c.deploy_actor_target = !online;

  l2f::ShutdownSignal shutdown;
  try {
    l2f::setup_logging("train", "", log_level);
    const auto line = l2f::learner::run_train_command(c, [&shutdown] { return shutdown.requested(); });
    l2f::log_process_resources();
    std::printf("%s\n", line.dump().c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "l2f-train: %s\n", e.what());
    return 1;
  }
}
