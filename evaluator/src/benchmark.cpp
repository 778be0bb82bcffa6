// Hover and tracking benchmarks on one policy (issue 5; FACTS.md sections 5 and 9).
#include "l2f/evaluator/benchmark.hpp"

#include <cmath>
#include <stdexcept>

#include "l2f/actor/evaluation.hpp"
#include "l2f/config.hpp"
#include "l2f/policy.hpp"
#include "l2f/trajectory.hpp"

namespace l2f::evaluator {

Benchmark benchmark_from_name(const std::string& name) {
  if (name == "hover") return Benchmark::kHover;
  if (name == "tracking") return Benchmark::kTracking;
  throw std::invalid_argument("unknown benchmark '" + name + "' (hover or tracking)");
}

const char* benchmark_name(Benchmark benchmark) { return benchmark == Benchmark::kHover ? "hover" : "tracking"; }

XyHistogram xy_histogram(const std::vector<std::vector<std::array<float, 3>>>& trajectories, double range_m,
                         int bins) {
  if (!(range_m > 0) || bins < 1) throw std::invalid_argument("xy_histogram: range_m > 0 and bins >= 1 required");
  XyHistogram h;
  h.range_m = range_m;
  h.bins = bins;
  h.counts.assign(static_cast<std::size_t>(bins) * static_cast<std::size_t>(bins), 0);
  const double cell = 2 * range_m / bins;
  for (const auto& path : trajectories)
    for (const auto& p : path) {
      const double fx = (p[0] + range_m) / cell, fy = (p[1] + range_m) / cell;
      if (!(fx >= 0 && fx < bins && fy >= 0 && fy < bins)) continue;
      ++h.counts[static_cast<std::size_t>(fy) * static_cast<std::size_t>(bins) + static_cast<std::size_t>(fx)];
    }
  return h;
}

namespace {

nlohmann::json run(const BatchPolicy& policy, const BenchmarkOptions& options, double position_clip_m,
                   double velocity_clip_mps) {
  nlohmann::json j;
  if (options.benchmark == Benchmark::kHover) {
    EvaluationOptions eval;
    eval.episodes = options.episodes;
    eval.seed = options.seed;
    // The histogram needs the positions even when the JSON does not keep them.
    eval.record_trajectories = true;
    eval.observation_noise = !options.reference_rules;
    eval.disturbances = !options.reference_rules;
    EvaluationResult r = evaluate_policy(options.environment, policy, eval);
    const XyHistogram h = xy_histogram(r.trajectories_m, 0.6, 30);
    if (!options.record_trajectories) r.trajectories_m.clear();
    j = to_json(r);
    j["xy_histogram"] = {{"range_m", h.range_m}, {"bins", h.bins}, {"counts", h.counts}};
    j["rules"] = options.reference_rules ? "reference" : "facts_section_9";
  } else {
    TrackingOptions t;
    t.interval_s = options.interval_s;
    t.cycles = options.cycles;
    t.seed = options.seed;
    t.position_offset_clip_m = position_clip_m;
    t.velocity_offset_clip_mps = velocity_clip_mps;
    j = to_json(track_figure_eight(options.environment, policy, t));
  }
  j["benchmark"] = benchmark_name(options.benchmark);
  j["seed"] = options.seed;
  return j;
}

}  // namespace

nlohmann::json run_benchmark(const BatchPolicy& policy, const BenchmarkOptions& options) {
  return run(policy, options, 0.6, 2.0);
}

nlohmann::json run_benchmark(const policy::PolicySnapshot& snapshot, const BenchmarkOptions& options) {
  const int expected = evaluation_parameters<float>(options.environment).actor_observation_size();
  const int input = snapshot.layers_size() > 0 ? static_cast<int>(snapshot.layers(0).input_size()) : 0;
  if (input != expected)
    throw policy::SnapshotError("policy snapshot takes " + std::to_string(input) + " observations, the environment gives " +
                        std::to_string(expected) + " (action_history_length " +
                        std::to_string(options.environment.action_history_length()) + ")");
  nlohmann::json j = run(policy::PolicyRunner(snapshot), options, snapshot.position_offset_clip_m(),
                         snapshot.velocity_offset_clip_mps());
  const std::uint64_t hash = config::environment_hash(options.environment);
  j["policy"] = {{"run_id", snapshot.run_id()},
                 {"policy_version", snapshot.policy_version()},
                 {"training_step", snapshot.training_step()},
                 {"environment_hash", snapshot.environment_hash()},
                 // 0 or absent: the producer did not record one.
                 {"environment_hash_matches", snapshot.environment_hash() == 0 || snapshot.environment_hash() == hash}};
  return j;
}

}  // namespace l2f::evaluator
