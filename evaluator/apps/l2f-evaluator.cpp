// l2f-evaluator: benchmarks of one saved policy (issue 5): hover rollouts by the evaluation
// protocol of FACTS.md section 9, or the figure-eight tracking of FACTS section 5.
#include <CLI/CLI.hpp>

#include <atomic>
#include <fstream>
#include <iostream>

#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/evaluator/benchmark.hpp"
#include "l2f/evaluator/follow.hpp"
#include "l2f/evaluator/geometric_controller.hpp"
#include "l2f/evaluator/selection.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"
#include "l2f/policy.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-evaluator: hover and figure-eight tracking benchmarks of a policy snapshot"};
  std::string policy_path, controller, benchmark = "hover", config_path, out_path, log_level = "info";
  l2f::evaluator::BenchmarkOptions options;
  bool no_trajectories = false;
  auto* policy_option = app.add_option("--policy", policy_path, "Policy snapshot (policy.pb) to evaluate");
  app.add_option("--controller", controller, "Evaluate a built-in controller instead of a snapshot")
      ->check(CLI::IsMember({"geometric"}))
      ->excludes(policy_option);
  app.add_option("--benchmark", benchmark, "hover (FACTS 9 rollouts) or tracking (figure eight, FACTS 5)")
      ->check(CLI::IsMember({"hover", "tracking"}))
      ->capture_default_str();
  app.add_option("--episodes", options.episodes, "Hover: episodes")->check(CLI::Range(1, 10000))->capture_default_str();
  app.add_option("--seed", options.seed, "Fixed evaluation seed of the test starts (independent of training)")
      ->capture_default_str();
  std::uint64_t validation_seed = l2f::evaluator::kValidationSeed;
  app.add_option("--validation-seed", validation_seed,
                 "Seed of the validation starts that --follow evaluates on and that choose best_policy.pb "
                 "(must differ from --seed)")
      ->capture_default_str();
  app.add_option("--interval-s", options.interval_s, "Tracking: seconds per cycle (5.5 normal, 15 slow)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--cycles", options.cycles, "Tracking: cycles after the 2 s ramp")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--config", config_path, "Run config (text proto) the policy was trained with; default: the paper's");
  std::string airframe_path;
  app.add_option("--airframe", airframe_path,
                 "Fly on this airframe instead of the config's (a DynamicsConfig text proto, e.g. "
                 "deploy/airframes/crazyflie-heavy.textproto); the rest of the environment stays the config's");
  bool reference_rules = false;
  app.add_flag("--reference-rules", reference_rules,
               "Hover: fly as the reference's own evaluation program did (no observation noise, no "
               "disturbances; common/include/l2f/evaluation.hpp), for comparing with its figures");
  app.add_option("--out", out_path, "Write the result JSON here (default: stdout)");
  app.add_flag("--no-trajectories", no_trajectories, "Hover: leave the per-episode positions out of the JSON");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off")->capture_default_str();
  bool follow = false;
  l2f::evaluator::FollowOptions follow_options;
  unsigned domain_id = 0;
  auto* follow_flag = app.add_flag("--follow", follow,
                                   "Evaluate new policy versions live from the policy topic (DDS); the environment "
                                   "comes from the learner's run configuration");
  follow_flag->excludes(policy_option);
  app.add_option("--run-dir", follow_options.run_directory, "Follow: results are appended to RUN_DIR/evaluations.jsonl")
      ->needs(follow_flag);
  app.add_option("--every-steps", follow_options.every_steps,
                 "Follow: at most one evaluation per this many training steps")
      ->capture_default_str();
  app.add_option("--evaluator-id", follow_options.evaluator_id,
                 "Follow: this evaluator's id on the status and metrics topics (one per live benchmark)")
      ->needs(follow_flag)
      ->capture_default_str();
  app.add_option("--domain-id", domain_id, "Follow: DDS domain id")->check(CLI::Range(0u, 232u));
  bool no_keep_best = false;
  app.add_flag("--no-keep-best", no_keep_best, "Follow: do not keep RUN_DIR/best_policy.pb (hover)")->needs(follow_flag);
  std::string finish_run_directory;
  bool final_policy_only = false;
  auto* finish_option =
      app.add_option("--finish-run", finish_run_directory,
                     "Validate the run's final policy RUN_DIR/policy.pb, deliver the best validated policy "
                     "(best_policy.pb) and write its test evaluation to RUN_DIR/eval.json and the final policy's to "
                     "RUN_DIR/eval-final-policy.json")
          ->excludes(policy_option)
          ->excludes(follow_flag);
  app.add_flag("--final-policy-only", final_policy_only, "Finish: deliver policy.pb whatever the validation says")
      ->needs(finish_option);
  L2F_CLI_PARSE(app, argc, argv);
  if (!finish_run_directory.empty()) {
    if (validation_seed == options.seed) {
      std::cerr << "--validation-seed must differ from --seed (the test starts must not choose the policy)\n";
      return 2;
    }
    l2f::setup_logging("evaluator", "", log_level);
    try {
      l2f::evaluator::RunResultOptions run_options;
      run_options.select_best = !final_policy_only;
      run_options.validation_seed = validation_seed;
      run_options.test_seed = options.seed;
      run_options.episodes = options.episodes;
      const auto result = l2f::evaluator::finish_run(finish_run_directory, run_options);
      const auto& selection = result["selection"];
      spdlog::info("final policy (version {}): test survival_rate {}, final_position_error_m {}",
                   selection["final_policy"]["policy_version"].dump(), selection["final_policy"]["survival_rate"].dump(),
                   selection["final_policy"]["final_position_error_m"].dump());
      spdlog::info("delivered {} (version {}; {}): test survival_rate {}, final_position_error_m {}",
                   selection["policy_file"].get<std::string>(), result["policy"]["policy_version"].dump(),
                   selection["rule"].get<std::string>(), result["survival_rate"].dump(),
                   result["final_position_error_m"].dump());
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
      return 1;
    }
    return 0;
  }

  if (follow) {
    l2f::ShutdownSignal shutdown;
    std::atomic<bool> stop{false};
    shutdown.on_request([&stop] { stop = true; });
    l2f::setup_logging("evaluator", follow_options.evaluator_id, log_level);
    try {
      if (follow_options.run_directory.empty()) throw std::invalid_argument("--follow needs --run-dir");
      follow_options.benchmark = options;
      follow_options.benchmark.benchmark = l2f::evaluator::benchmark_from_name(benchmark);
      follow_options.benchmark.seed = validation_seed;
      follow_options.keep_best = !no_keep_best;
      const l2f::dds::Participant participant(domain_id);
      const auto done = l2f::evaluator::follow(participant, follow_options, stop);
      spdlog::info("stopped after {} evaluations", done);
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
      return 1;
    }
    return 0;
  }

  l2f::setup_logging("evaluator", "", log_level);
  try {
    if (policy_path.empty() && controller.empty()) throw std::invalid_argument("give --policy FILE or --controller NAME");
    options.benchmark = l2f::evaluator::benchmark_from_name(benchmark);
    options.record_trajectories = !no_trajectories;
    options.reference_rules = reference_rules;
    if (!config_path.empty()) options.environment = l2f::config::load_file(config_path).environment();
    if (!airframe_path.empty()) {
      *options.environment.mutable_dynamics() = l2f::config::load_airframe_file(airframe_path);
      spdlog::info("airframe {}", airframe_path);
    }
    const std::string what = policy_path.empty() ? controller : policy_path;
    if (options.benchmark == l2f::evaluator::Benchmark::kHover)
      spdlog::info("hover benchmark of {}: {} episodes, evaluation seed {}", what, options.episodes, options.seed);
    else
      spdlog::info("tracking benchmark of {}: {:.1f} s per cycle, {} cycles", what, options.interval_s, options.cycles);
    nlohmann::json result;
    if (!policy_path.empty()) {
      const auto snapshot = l2f::policy::load_snapshot(policy_path);
      result = l2f::evaluator::run_benchmark(snapshot, options);
      if (!result["policy"]["environment_hash_matches"].get<bool>() && airframe_path.empty())
        spdlog::warn("the policy was trained in another environment (environment_hash differs from --config)");
      result["policy"]["path"] = policy_path;
    } else {
      const auto dynamics = l2f::evaluation_parameters<float>(options.environment).dynamics;
      result = l2f::evaluator::run_benchmark(l2f::evaluator::geometric_controller(dynamics), options);
      result["controller"] = controller;
    }
    if (!airframe_path.empty()) result["airframe"] = airframe_path;
    if (options.benchmark == l2f::evaluator::Benchmark::kHover)
      spdlog::info("survival_rate {:.3f}, mean_episode_steps {:.1f}, position_rmse_m {:.4f}, final_position_error_m {}",
                   result["survival_rate"].get<double>(), result["mean_episode_steps"].get<double>(),
                   result["position_rmse_m"].get<double>(), result["final_position_error_m"].dump());
    else
      spdlog::info("rmse_m {}, rmse_xy_m {}, max_error_m {}, terminated {} after {} of {} steps",
                   result["rmse_m"].dump(), result["rmse_xy_m"].dump(), result["max_error_m"].dump(),
                   result["terminated"].get<bool>(), result["flown_steps"].get<std::size_t>(),
                   result["planned_steps"].get<std::size_t>());
    if (out_path.empty()) {
      std::cout << result.dump() << "\n";
    } else {
      std::ofstream out(out_path);
      if (!out) throw std::runtime_error("cannot write " + out_path);
      out << result.dump() << "\n";
      if (!out) throw std::runtime_error("failed writing " + out_path);
      spdlog::info("wrote {}", out_path);
    }
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
