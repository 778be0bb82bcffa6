// l2f-train as one function (l2f/learner/train_command.hpp).
#include "l2f/learner/train_command.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "l2f/config.hpp"
#include "l2f/evaluator/benchmark.hpp"
#include "l2f/evaluator/selection.hpp"
#include "l2f/file_io.hpp"
#include "l2f/learner/progress.hpp"
#include "l2f/learner/trainer.hpp"
#include "l2f/log.hpp"

namespace l2f::learner {
namespace {

nlohmann::json optional_number(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

std::unique_ptr<Trainer> make_trainer(const TrainCommand& c) {
  if (c.resume_path.empty()) {
    if (c.config_path.empty()) throw std::runtime_error("--config is required unless --resume is given");
    TrainerOptions options;
    options.config = config::load_file(c.config_path);
    options.seed = c.seed;
    options.workers = c.workers.value_or(2);
    options.reuse_critic_batch = c.reuse_critic_batch;
    options.deploy_actor_target = c.deploy_actor_target;
    return std::make_unique<Trainer>(options);
  }
  auto trainer = Trainer::resume(c.resume_path, c.workers);
  if (!c.config_path.empty()) {
    const auto given = config::load_file(c.config_path);
    if (config::environment_hash(given.environment()) != config::environment_hash(trainer->config().environment()) ||
        given.td3().SerializeAsString() != trainer->config().td3().SerializeAsString())
      throw std::runtime_error("--config " + c.config_path + " differs from the config in " + c.resume_path +
                               " (a resumed run keeps its config; leave --config out)");
  }
  spdlog::info("resumed {} at step {}", c.resume_path, trainer->steps());
  return trainer;
}

}  // namespace

nlohmann::json run_train_command(const TrainCommand& c, const std::function<bool()>& stop_requested) {
  const auto trainer = make_trainer(c);
  const auto& config = trainer->config();
  TrainOutputs out;
  out.directory = c.out_directory;
  out.total_steps = c.steps > 0 ? c.steps : config.total_steps();
  out.checkpoint_interval_steps = c.checkpoint_interval_steps.value_or(config.service().checkpoint_interval_steps());
  out.checkpoints_kept = config.service().checkpoints_kept();
  out.checkpoint_replay = config.service().checkpoint_replay() && c.checkpoint_replay;
  out.durable_checkpoints = c.durable_checkpoints;
  out.append_curve = !c.resume_path.empty();
  out.progress_in_place = is_terminal(stderr);
  out.evaluate = c.evaluate;
  out.stop_requested = stop_requested;
  std::unique_ptr<evaluator::BestPolicyKeeper> keeper;
  evaluator::BenchmarkOptions validation;
  if (c.keep_best_every_steps > 0) {
    std::filesystem::create_directories(c.out_directory);
    // finish_run reads the run's environment from here, as in a deploy/train.sh run directory.
    write_file_atomically(c.out_directory + "/config.textproto", config::to_text(config));
    keeper = std::make_unique<evaluator::BestPolicyKeeper>(c.out_directory, trainer->run_id(),
                                                            evaluator::survival_floors(config.selection()));
    validation.benchmark = evaluator::Benchmark::kHover;
    validation.seed = evaluator::kValidationSeed;
    validation.environment = config.environment();
    validation.record_trajectories = false;
    out.validation_interval_steps = c.keep_best_every_steps;
    out.on_validation_point = [&](Trainer& t) {
      const auto snapshot = t.snapshot();
      const auto validated = evaluator::run_validation(snapshot, validation, config);
      // As the service's curve has it (l2f-monitor): with validation airframes, the lowest of all.
      t.note_validation(validated.value("survival_rate", std::nan("")));
      if (keeper->offer(snapshot, validated))
        spdlog::info("step {}: version {} is the best validated policy so far", t.steps(), snapshot.policy_version());
    };
  }
  const auto result = train(*trainer, out);

  nlohmann::json line;
  line["steps"] = result.steps;
  line["wall_s"] = std::round(result.wall_s * 100) / 100;
  if (result.evaluation) {
    const auto& e = *result.evaluation;
    line["survival_rate"] = e.survival_rate;
    line["mean_episode_steps"] = e.mean_episode_steps;
    line["position_rmse_m"] = e.position_rmse_m;
    line["final_position_error_m"] = optional_number(e.final_position_error_m);
    line["evaluation_wall_s"] = std::round(result.evaluation_wall_s * 100) / 100;
  }
  if (result.other_actor_evaluation) {
    const auto& e = *result.other_actor_evaluation;
    line["other_actor"] = {{"actor", c.deploy_actor_target ? "online" : "target"},
                           {"survival_rate", e.survival_rate},
                           {"final_position_error_m", optional_number(e.final_position_error_m)}};
  }
  if (keeper && result.steps == out.total_steps) {
    const auto delivered = evaluator::finish_run(c.out_directory, evaluator::RunResultOptions{});
    const auto& selection = delivered["selection"];
    line["delivered"] = {{"policy_file", selection["policy_file"]},
                         {"policy_version", selection.value("policy_version", delivered["policy"]["policy_version"])},
                         {"training_step", selection.value("training_step", delivered["policy"]["training_step"])},
                         {"survival_rate", delivered["survival_rate"]},
                         {"final_position_error_m", delivered["final_position_error_m"]}};
  }
  line["critic_updates"] = trainer->td3().critic_updates();
  line["actor_updates"] = trainer->td3().actor_updates();
  // The whole process's use, training and evaluation included: the peak resident set is what the
  // README's performance figures quote, and the CPU seconds are about workers x wall_s (the
  // update threads spin while they wait for each other).
  const ProcessResources used = process_resources();
  line["cpu_s"] = std::round((used.user_cpu_s + used.system_cpu_s) * 100) / 100;
  line["max_resident_mb"] = std::round(used.max_resident_mb * 10) / 10;
  return line;
}

}  // namespace l2f::learner
