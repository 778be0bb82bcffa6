// The one-policy benchmarks and the end of a run (l2f/evaluator/commands.hpp); the live
// evaluator's command is in dds_follow.cpp.
#include "l2f/evaluator/commands.hpp"

#include <spdlog/spdlog.h>

#include <fstream>
#include <iostream>
#include <stdexcept>

#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/evaluator/geometric_controller.hpp"
#include "l2f/log.hpp"
#include "l2f/policy.hpp"

namespace l2f::evaluator {

namespace {

void write_result(const nlohmann::json& result, const std::string& out_path) {
  if (out_path.empty()) {
    std::cout << result.dump() << "\n";
    return;
  }
  std::ofstream out(out_path);
  if (!out) throw std::runtime_error("cannot write " + out_path);
  out << result.dump() << "\n";
  if (!out) throw std::runtime_error("failed writing " + out_path);
  spdlog::info("wrote {}", out_path);
}

// Hover and tracking differ only in their options and in the lines they log.
int run_one_benchmark(const FlownCommand& command, BenchmarkOptions options) {
  try {
    setup_logging("evaluator", "", command.log_level);
    if (command.policy_path.empty() && command.controller.empty())
      throw std::invalid_argument("give --policy FILE or --controller NAME");
    if (!command.config_path.empty()) options.environment = config::load_file(command.config_path).environment();
    if (!command.airframe_path.empty()) {
      *options.environment.mutable_dynamics() = config::load_airframe_file(command.airframe_path);
      spdlog::info("airframe {}", command.airframe_path);
    }
    const bool hover = options.benchmark == Benchmark::kHover;
    const std::string& what = command.policy_path.empty() ? command.controller : command.policy_path;
    if (hover)
      spdlog::info("hover benchmark of {}: {} episodes, evaluation seed {}", what, options.episodes, options.seed);
    else
      spdlog::info("tracking benchmark of {}: {:.1f} s per cycle, {} cycles", what, options.interval_s, options.cycles);
    nlohmann::json result;
    if (!command.policy_path.empty()) {
      const auto snapshot = policy::load_snapshot(command.policy_path);
      result = run_benchmark(snapshot, options);
      if (!result["policy"]["environment_hash_matches"].get<bool>() && command.airframe_path.empty())
        spdlog::warn("the policy was trained in another environment (environment_hash differs from --config)");
      result["policy"]["path"] = command.policy_path;
    } else {
      if (command.controller != "geometric")
        throw std::invalid_argument("unknown controller '" + command.controller + "' (geometric)");
      const auto dynamics = evaluation_parameters<float>(options.environment).dynamics;
      result = run_benchmark(geometric_controller(dynamics), options);
      result["controller"] = command.controller;
    }
    if (!command.airframe_path.empty()) result["airframe"] = command.airframe_path;
    if (hover)
      spdlog::info("survival_rate {:.3f}, mean_episode_steps {:.1f}, position_rmse_m {:.4f}, final_position_error_m {}",
                   result["survival_rate"].get<double>(), result["mean_episode_steps"].get<double>(),
                   result["position_rmse_m"].get<double>(), result["final_position_error_m"].dump());
    else
      spdlog::info("rmse_m {}, rmse_xy_m {}, max_error_m {}, terminated {} after {} of {} steps",
                   result["rmse_m"].dump(), result["rmse_xy_m"].dump(), result["max_error_m"].dump(),
                   result["terminated"].get<bool>(), result["flown_steps"].get<std::size_t>(),
                   result["planned_steps"].get<std::size_t>());
    write_result(result, command.out_path);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return cli::kRuntimeFailure;
  }
  return cli::kSuccess;
}

}  // namespace

int run_hover(const HoverCommand& command) {
  BenchmarkOptions options;
  options.benchmark = Benchmark::kHover;
  options.seed = command.seed;
  options.episodes = command.episodes;
  options.reference_rules = command.reference_rules;
  options.record_trajectories = command.record_trajectories;
  return run_one_benchmark(command, options);
}

int run_tracking(const TrackingCommand& command) {
  BenchmarkOptions options;
  options.benchmark = Benchmark::kTracking;
  options.seed = command.seed;
  options.interval_s = command.interval_s;
  options.cycles = command.cycles;
  return run_one_benchmark(command, options);
}

int run_finish_run(const FinishRunCommand& command) {
  if (command.validation_seed == command.test_seed) {
    std::cerr << "--validation-seed must differ from --seed (the test starts must not choose the policy)\n";
    return cli::kUsageError;
  }
  try {
    setup_logging("evaluator", "", command.log_level);
    RunResultOptions options;
    options.select_best = command.select_best;
    options.validation_seed = command.validation_seed;
    options.test_seed = command.test_seed;
    options.episodes = command.episodes;
    const auto result = finish_run(command.run_directory, options);
    const auto& selection = result["selection"];
    spdlog::info("final policy (version {}): test survival_rate {}, final_position_error_m {}",
                 selection["final_policy"]["policy_version"].dump(), selection["final_policy"]["survival_rate"].dump(),
                 selection["final_policy"]["final_position_error_m"].dump());
    spdlog::info("delivered {} (version {}; {}): test survival_rate {}, final_position_error_m {}",
                 selection["policy_file"].get<std::string>(), result["policy"]["policy_version"].dump(),
                 selection["rule"].get<std::string>(), result["survival_rate"].dump(),
                 result["final_position_error_m"].dump());
    // The summary on standard output (the log is on standard error): deploy/train.sh shows it.
    const auto figures = [](const nlohmann::json& from) {
      nlohmann::ordered_json out = nlohmann::ordered_json::object();
      for (const char* key : kHoverFigures) out[key] = from.contains(key) ? from[key] : nlohmann::json();
      return out.dump();
    };
    std::cout << "last policy (version " << selection["final_policy"]["policy_version"].dump()
              << "): " << figures(selection["final_policy"]) << "\n"
              << "delivered " << selection["policy_file"].get<std::string>() << " (version "
              << result["policy"]["policy_version"].dump() << " at step " << result["policy"]["training_step"].dump()
              << "): " << figures(result) << std::endl;
    log_process_resources();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return cli::kRuntimeFailure;
  }
  return cli::kSuccess;
}

}  // namespace l2f::evaluator
