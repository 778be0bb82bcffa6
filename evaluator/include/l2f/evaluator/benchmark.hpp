// The evaluator's benchmarks on one policy (issue 5): hover rollouts by the evaluation protocol
// (FACTS.md section 9) and the figure-eight tracking of FACTS section 5. One entry point,
// run_benchmark(), so that the one-policy subcommands and the live evaluator (follow) produce
// the same JSON.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "config.pb.h"
#include "l2f/evaluation.hpp"
#include "policy.pb.h"

namespace l2f::evaluator {

enum class Benchmark { kHover, kTracking };

// "hover" or "tracking"; throws std::invalid_argument naming the accepted values otherwise.
Benchmark benchmark_from_name(const std::string& name);
const char* benchmark_name(Benchmark benchmark);

struct BenchmarkOptions {
  Benchmark benchmark = Benchmark::kHover;
  // Hover: episodes and the fixed evaluation seed (FACTS section 9).
  int episodes = 100;
  std::uint64_t seed = 0;
  // Tracking: seconds per figure-eight cycle (5.5 normal, 15 slow) and full cycles flown.
  double interval_s = 5.5;
  int cycles = 2;
  // Hover: keep every episode's positions in the JSON (for the figures).
  bool record_trajectories = true;
  // Hover: fly without observation noise and disturbances, as the reference's own evaluation
  // did (EvaluationOptions); the JSON says so ("rules": "reference", else "facts_section_9").
  bool reference_rules = false;
  // The training environment; the benchmarks derive their own from it (evaluation_parameters).
  config::EnvironmentConfig environment;
};

// Square histogram of visited xy positions for the state-visitation density plot.
struct XyHistogram {
  double range_m = 0.6;  // covers [-range, range] on both axes
  int bins = 30;
  // counts[iy * bins + ix]; positions outside the range are not counted.
  std::vector<std::uint64_t> counts;
};
XyHistogram xy_histogram(const std::vector<std::vector<std::array<float, 3>>>& trajectories_m, double range_m,
                         int bins);

// Hover: to_json(EvaluationResult) plus "benchmark", "seed" and "xy_histogram". Tracking:
// to_json(TrackingResult) plus "seed". Throws std::invalid_argument on bad options.
nlohmann::json run_benchmark(const BatchPolicy& policy, const BenchmarkOptions& options);

// The same for a snapshot (common/include/l2f/policy.hpp): verified, then its network as the
// policy (tracking uses the snapshot's offset clip limits), plus a "policy" block (run_id,
// policy_version, training_step, environment_hash and whether it matches options.environment).
// Throws policy::SnapshotError when verification fails or the snapshot cannot fly in this
// environment (observation size).
nlohmann::json run_benchmark(const policy::PolicySnapshot& snapshot, const BenchmarkOptions& options);

}  // namespace l2f::evaluator
