// The live evaluator (l2f/evaluator/follow.hpp) and its command (l2f-evaluator follow,
// l2f/evaluator/commands.hpp): the evaluator's only DDS code.
#include "l2f/evaluator/follow.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <optional>

#include "l2f/actor/dds_adapters.hpp"
#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/evaluator/commands.hpp"
#include "l2f/evaluator/selection.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/reporter.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/log.hpp"
#include "l2f/policy.hpp"
#include "l2f/shutdown.hpp"

namespace l2f::evaluator {

using namespace std::chrono_literals;

namespace {

// The JSON numbers of a result that go on the metrics topic (null becomes NaN there).
std::vector<std::pair<std::string, double>> result_values(const nlohmann::json& result) {
  std::vector<std::pair<std::string, double>> values;
  for (const char* key : {"survival_rate", "mean_episode_steps", "position_rmse_m", "final_position_error_m",
                          "mean_speed_mps", "rmse_m", "rmse_xy_m", "max_error_m"}) {
    if (!result.contains(key)) continue;
    const auto& v = result[key];
    values.emplace_back(key, v.is_number() ? v.get<double>() : std::nan(""));
  }
  if (result.contains("terminated") && result["terminated"].is_boolean())
    values.emplace_back("terminated", result["terminated"].get<bool>() ? 1.0 : 0.0);
  return values;
}

}  // namespace

std::uint64_t follow(const dds::Participant& participant, const FollowOptions& options,
                     const std::atomic<bool>& stop) {
  idl::ProcessReporter reporter(participant, "evaluator", options.evaluator_id);
  reporter.heartbeat("waiting_for_configuration", 0, 0, true);
  const auto run = actor::wait_for_run_configuration(participant, stop, [&] {
    reporter.heartbeat("waiting_for_configuration", 0, 0);
  });
  if (!run) return 0;
  BenchmarkOptions benchmark = options.benchmark;
  benchmark.environment = run->run_config.environment();
  // Live results go on the metrics topic and into a JSON line each: no trajectories.
  benchmark.record_trajectories = false;
  spdlog::info("following run {}: {} benchmark every {} training steps", run->run_id,
               benchmark_name(benchmark.benchmark), options.every_steps);

  // The actors' policy reader: the run and its learner pinned, versions and training steps
  // rising per participant, rejections counted and logged. Its newest snapshot is always the
  // learner's newest, so a snapshot that is not due now never blocks a later one that is.
  actor::DdsPolicySource policies(participant,
                                  environment_parameters<float>(benchmark.environment).actor_observation_size(),
                                  idl::PolicyStream::kDeployed);
  policies.follow_run(*run);

  std::filesystem::create_directories(options.run_directory);
  EvaluationLog log(options.run_directory);
  std::optional<BestPolicyKeeper> keeper;
  if (options.keep_best && benchmark.benchmark == Benchmark::kHover)
    keeper.emplace(options.run_directory, run->run_id, survival_floors(run->run_config.selection()));
  std::uint64_t evaluated_version = 0, last_evaluated_step = 0, evaluations = 0;
  bool evaluated_any = false;
  while (!stop) {
    const auto newest = policies.latest_snapshot();
    const bool due = newest && newest->policy_version() > evaluated_version &&
                     (!evaluated_any || newest->training_step() >= last_evaluated_step + options.every_steps);
    if (!due) {
      reporter.heartbeat("waiting_for_policy", evaluated_version, last_evaluated_step);
      policies.wait(200ms);
      continue;
    }
    const std::uint64_t rejected = policies.rejected();
    const policy::PolicySnapshot snapshot = *newest;
    reporter.heartbeat("evaluating", snapshot.policy_version(), snapshot.training_step(), true);
    // Hover versions are validated as the run's selection says (its validation airframes too).
    nlohmann::json result = benchmark.benchmark == Benchmark::kHover ? run_validation(snapshot, benchmark, run->run_config)
                                                                     : run_benchmark(snapshot, benchmark);
    tag_evaluation(result, snapshot, options.evaluator_id);
    auto values = result_values(result);
    values.emplace_back("policy_version", static_cast<double>(snapshot.policy_version()));
    values.emplace_back("rejected_policies", static_cast<double>(rejected));
    if (keeper) {
      try {
        if (keeper->offer(snapshot, result))
          spdlog::info("policy version {} is the best validated so far: {}", snapshot.policy_version(),
                       keeper->policy_path());
      } catch (const std::exception& e) {
        // The evaluations go on; the kept files are the previous best (atomic writes).
        spdlog::error("cannot keep policy version {} as the best: {}", snapshot.policy_version(), e.what());
      }
      if (const auto& best = keeper->best()) {
        values.emplace_back("best_policy_version", static_cast<double>((*best)["policy_version"].get<std::uint64_t>()));
        values.emplace_back("best_survival_rate", (*best)["validation"]["survival_rate"].get<double>());
      }
    }
    reporter.publish_metrics(snapshot.training_step(), values);
    log.append(result);
    spdlog::info("policy version {} at step {}: {}", snapshot.policy_version(), snapshot.training_step(),
                 nlohmann::json(values).dump());
    evaluated_any = true;
    evaluated_version = snapshot.policy_version();
    last_evaluated_step = snapshot.training_step();
    ++evaluations;
  }
  reporter.heartbeat("stopped", evaluated_version, last_evaluated_step, true);
  return evaluations;
}

int run_follow(const FollowCommand& command) {
  ShutdownSignal shutdown;
  std::atomic<bool> stop{false};
  shutdown.on_request([&stop] { stop = true; });
  try {
    setup_logging("evaluator", command.evaluator_id, command.log_level);
    if (command.run_directory.empty()) throw std::invalid_argument("--follow needs --run-dir");
    FollowOptions options;
    options.run_directory = command.run_directory;
    options.evaluator_id = command.evaluator_id;
    options.every_steps = command.every_steps;
    options.keep_best = command.keep_best;
    options.benchmark.benchmark = command.benchmark;
    options.benchmark.episodes = command.episodes;
    options.benchmark.interval_s = command.interval_s;
    options.benchmark.cycles = command.cycles;
    options.benchmark.seed = command.validation_seed;
    const dds::Participant participant(command.domain_id);
    const auto done = follow(participant, options, stop);
    spdlog::info("stopped after {} evaluations", done);
    log_process_resources();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return cli::kRuntimeFailure;
  }
  return cli::kSuccess;
}

}  // namespace l2f::evaluator
