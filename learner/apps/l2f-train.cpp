// l2f-train: the single-process trainer (one environment, the paper's loop, no DDS). Writes
// DIR/policy.pb, DIR/checkpoint.pb, DIR/curve.jsonl and DIR/curve.csv (l2f/learner/curve.hpp), shows the
// progress line (l2f/learner/progress.hpp), evaluates the final policy (FACTS.md
// section 9) and prints one JSON line: {"steps", "wall_s", "survival_rate",
// "mean_episode_steps", "position_rmse_m", "final_position_error_m", ...}.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/evaluator/benchmark.hpp"
#include "l2f/evaluator/selection.hpp"
#include "l2f/file_io.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/progress.hpp"
#include "l2f/learner/trainer.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-train: trains a quadrotor hover policy with TD3 from the constant reward in one process "
               "(FACTS.md section 4), writes DIR/policy.pb, DIR/checkpoint.pb, DIR/curve.jsonl and DIR/curve.csv, shows a progress line "
               "with ETA on stderr, and prints the "
               "final evaluation (FACTS.md section 9) as one JSON line"};
  std::string config_path, out_dir, resume_path, log_level = "info";
  std::uint64_t seed = 0, steps = 0, checkpoint_interval = 0;
  int workers = 2;
  bool no_replay = false, no_eval = false, no_fsync = false, checkpoint_interval_set = false, fresh_actor_batch = false,
       deploy_online_actor = false;
  app.add_option("--config", config_path, "run config (text proto, e.g. deploy/configs/paper.textproto)");
  app.add_option("--seed", seed, "training seed (networks, environment, exploration)");
  app.add_option("--steps", steps, "total environment steps (with --resume: the total, not the remainder); "
                                   "default: the config's total_steps");
  app.add_option("--out", out_dir, "output directory")->required();
  app.add_option("--resume", resume_path, "continue from this checkpoint (its config, seed and workers)");
  app.add_option("--workers", workers,
                 "data-parallel shares of each TD3 update, one thread each (the result depends on the count, "
                 "never on thread timing; a resume keeps the stored count)")->check(CLI::Range(1, 64));
  auto* interval = app.add_option("--checkpoint-interval", checkpoint_interval,
                                  "periodic checkpoints every N steps into DIR/checkpoints (0: none); default: the "
                                  "config's service.checkpoint_interval_steps");
  app.add_flag("--no-replay-in-checkpoint", no_replay, "leave the replay buffer out of checkpoints");
  app.add_flag("--no-fsync", no_fsync, "do not fsync checkpoints (safe against killed processes, not power loss)");
  app.add_flag("--no-eval", no_eval, "skip the final evaluation");
  app.add_flag("--fresh-actor-batch", fresh_actor_batch,
               "sample a minibatch of its own for every actor update (default: reuse the critic update's)");
  app.add_flag("--deploy-online-actor", deploy_online_actor,
               "snapshot and evaluate the online actor (default: the Polyak-averaged actor target)");
  std::uint64_t keep_best_every = 0;
  app.add_option("--keep-best-every", keep_best_every,
                 "every N steps evaluate the deployed policy on the validation starts and keep the best in "
                 "DIR/best_policy.pb; at the end choose between it and the last policy and test the chosen one on "
                 "the FACTS 9 test starts (DIR/eval.json), the same code as deploy/train.sh (0: off, the last "
                 "policy only; 20000 is the service's live cadence)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off");
  L2F_CLI_PARSE(app, argc, argv);
  checkpoint_interval_set = interval->count() > 0;

  l2f::ShutdownSignal shutdown;
  try {
    l2f::setup_logging("train", "", log_level);
    std::unique_ptr<l2f::learner::Trainer> trainer;
    if (!resume_path.empty()) {
      trainer = l2f::learner::Trainer::resume(resume_path);
      if (!config_path.empty()) {
        const auto given = l2f::config::load_file(config_path);
        if (l2f::config::environment_hash(given.environment()) !=
                l2f::config::environment_hash(trainer->config().environment()) ||
            given.td3().SerializeAsString() != trainer->config().td3().SerializeAsString())
          throw std::runtime_error("--config " + config_path + " differs from the config in " + resume_path +
                                   " (a resumed run keeps its config; leave --config out)");
      }
      spdlog::info("resumed {} at step {}", resume_path, trainer->steps());
    } else {
      if (config_path.empty()) throw std::runtime_error("--config is required unless --resume is given");
      l2f::learner::TrainerOptions options;
      options.config = l2f::config::load_file(config_path);
      options.seed = seed;
      options.workers = workers;
      options.reuse_critic_batch = !fresh_actor_batch;
      options.deploy_actor_target = !deploy_online_actor;
      trainer = std::make_unique<l2f::learner::Trainer>(options);
    }
    const auto& config = trainer->config();
    l2f::learner::TrainOutputs out;
    out.directory = out_dir;
    out.total_steps = steps > 0 ? steps : config.total_steps();
    out.checkpoint_interval_steps =
        checkpoint_interval_set ? checkpoint_interval : config.service().checkpoint_interval_steps();
    out.checkpoints_kept = config.service().checkpoints_kept();
    out.checkpoint_replay = config.service().checkpoint_replay() && !no_replay;
    out.durable_checkpoints = !no_fsync;
    out.append_curve = !resume_path.empty();
    out.progress_in_place = l2f::learner::is_terminal(stderr);
    out.evaluate = !no_eval;
    out.stop_requested = [&shutdown] { return shutdown.requested(); };
    std::unique_ptr<l2f::evaluator::BestPolicyKeeper> keeper;
    l2f::evaluator::BenchmarkOptions validation;
    if (keep_best_every > 0) {
      std::filesystem::create_directories(out_dir);
      // finish_run reads the run's environment from here, as in a deploy/train.sh run directory.
      l2f::write_file_atomically(out_dir + "/config.textproto", l2f::config::to_text(config));
      keeper = std::make_unique<l2f::evaluator::BestPolicyKeeper>(out_dir, trainer->run_id());
      validation.benchmark = l2f::evaluator::Benchmark::kHover;
      validation.seed = l2f::evaluator::kValidationSeed;
      validation.environment = config.environment();
      validation.record_trajectories = false;
      out.validation_interval_steps = keep_best_every;
      out.on_validation_point = [&](l2f::learner::Trainer& t) {
        const auto snapshot = t.snapshot();
        if (keeper->offer(snapshot, l2f::evaluator::run_benchmark(snapshot, validation)))
          spdlog::info("step {}: version {} is the best validated policy so far", t.steps(), snapshot.policy_version());
      };
    }
    const auto result = l2f::learner::train(*trainer, out);

    nlohmann::json line;
    line["steps"] = result.steps;
    line["wall_s"] = std::round(result.wall_s * 100) / 100;
    if (result.evaluation) {
      const auto& e = *result.evaluation;
      line["survival_rate"] = e.survival_rate;
      line["mean_episode_steps"] = e.mean_episode_steps;
      line["position_rmse_m"] = e.position_rmse_m;
      line["final_position_error_m"] =
          e.final_position_error_m ? nlohmann::json(*e.final_position_error_m) : nlohmann::json(nullptr);
      line["evaluation_wall_s"] = std::round(result.evaluation_wall_s * 100) / 100;
    }
    if (result.other_actor_evaluation) {
      const auto& e = *result.other_actor_evaluation;
      line["other_actor"] = {{"actor", deploy_online_actor ? "target" : "online"},
                             {"survival_rate", e.survival_rate},
                             {"final_position_error_m", e.final_position_error_m ? nlohmann::json(*e.final_position_error_m)
                                                                                 : nlohmann::json(nullptr)}};
    }
    if (keeper && result.steps == out.total_steps) {
      l2f::evaluator::RunResultOptions finish;
      const auto delivered = l2f::evaluator::finish_run(out_dir, finish);
      const auto& selection = delivered["selection"];
      line["delivered"] = {{"policy_file", selection["policy_file"]},
                           {"policy_version", selection.value("policy_version", delivered["policy"]["policy_version"])},
                           {"training_step", selection.value("training_step", delivered["policy"]["training_step"])},
                           {"survival_rate", delivered["survival_rate"]},
                           {"final_position_error_m", delivered["final_position_error_m"]}};
    }
    line["critic_updates"] = trainer->td3().critic_updates();
    line["actor_updates"] = trainer->td3().actor_updates();
    std::printf("%s\n", line.dump().c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "l2f-train: %s\n", e.what());
    return 1;
  }
}
