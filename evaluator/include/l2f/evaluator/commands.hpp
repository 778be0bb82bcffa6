// The programs of l2f-evaluator, one function per subcommand (hover, tracking, follow,
// finish-run): l2f-evaluator's main only turns its command line into one of these structs
// (command_line.hpp) and calls the matching function. Each sets up the log, does the work and
// returns the process's exit status (l2f/cli.hpp: 0, 1 on a runtime failure, 2 on a usage error
// found only after parsing); failures are logged, never thrown.
//
// Pure header (no DDS): run_follow is implemented in src/dds_follow.cpp, the only part that
// needs a transport.
#pragma once

#include <cstdint>
#include <string>
#include <variant>

#include "l2f/evaluator/benchmark.hpp"
#include "l2f/evaluator/selection.hpp"

namespace l2f::evaluator {

// What one benchmark flies (a policy snapshot or a built-in controller), in which environment,
// and where its result JSON goes.
struct FlownCommand {
  // Exactly one of the two: a snapshot file (policy.pb) or a built-in controller ("geometric").
  std::string policy_path;
  std::string controller;
  // The run config the policy was trained with (text proto); empty: the paper's defaults.
  std::string config_path;
  // A DynamicsConfig text proto flown instead of the config's airframe (deploy/airframes/).
  std::string airframe_path;
  // The fixed evaluation seed of the starts (FACTS section 9; independent of training).
  std::uint64_t seed = BenchmarkOptions{}.seed;
  // Empty: the result JSON goes to stdout.
  std::string out_path;
  std::string log_level = "info";
  bool operator==(const FlownCommand&) const = default;
};

// l2f-evaluator hover: the FACTS section 9 hover rollouts.
struct HoverCommand : FlownCommand {
  int episodes = BenchmarkOptions{}.episodes;
  // Fly as the reference's own evaluation did (no observation noise, no disturbances).
  bool reference_rules = false;
  // Keep every episode's positions in the JSON (for the figures).
  bool record_trajectories = true;
  bool operator==(const HoverCommand&) const = default;
};

// l2f-evaluator tracking: the figure eight of FACTS section 5.
struct TrackingCommand : FlownCommand {
  double interval_s = BenchmarkOptions{}.interval_s;
  int cycles = BenchmarkOptions{}.cycles;
  bool operator==(const TrackingCommand&) const = default;
};

// l2f-evaluator follow: the live evaluator of a run (follow.hpp), on DDS.
struct FollowCommand {
  // Results are appended to <run_directory>/evaluations.jsonl.
  std::string run_directory;
  std::string evaluator_id = "0";
  std::uint64_t every_steps = 20000;
  Benchmark benchmark = Benchmark::kHover;
  int episodes = BenchmarkOptions{}.episodes;
  double interval_s = BenchmarkOptions{}.interval_s;
  int cycles = BenchmarkOptions{}.cycles;
  // The starts every version is evaluated on (and best_policy.pb chosen by), never the test's.
  std::uint64_t validation_seed = kValidationSeed;
  // Hover only: keep <run_directory>/best_policy.pb.
  bool keep_best = true;
  unsigned domain_id = 0;
  std::string log_level = "info";
  bool operator==(const FollowCommand&) const = default;
};

// l2f-evaluator finish-run: the last step of a run (selection.hpp, finish_run).
struct FinishRunCommand {
  std::string run_directory;
  // false: deliver policy.pb whatever the validation says.
  bool select_best = true;
  std::uint64_t validation_seed = kValidationSeed;
  // The test starts (FACTS section 9); must differ from validation_seed.
  std::uint64_t test_seed = 0;
  int episodes = RunResultOptions{}.episodes;
  std::string log_level = "info";
  bool operator==(const FinishRunCommand&) const = default;
};

using Command = std::variant<HoverCommand, TrackingCommand, FollowCommand, FinishRunCommand>;

// The benchmark's JSON goes to command.out_path (or stdout), its summary to the log. A missing
// policy or controller, an unreadable file or a snapshot that cannot fly here: 1.
int run_hover(const HoverCommand& command);
int run_tracking(const TrackingCommand& command);
// Runs until SIGINT or SIGTERM (it installs l2f::ShutdownSignal, so it must be called before
// any other thread starts). No run directory, or no DDS participant: 1.
int run_follow(const FollowCommand& command);
// Equal seeds: 2 (the test starts must not choose the policy). A directory that is not a run: 1.
int run_finish_run(const FinishRunCommand& command);

}  // namespace l2f::evaluator
