// The evaluator's live mode (l2f-evaluator follow): evaluates new policy versions of a run as
// they arrive on the policy topic (at most one evaluation in flight, newest version first, at
// most one per `every_steps` training steps), publishes each result on the metrics topic and
// appends it to <run_dir>/evaluations.jsonl; a hover evaluator also keeps the run's best
// validated policy (l2f/evaluator/selection.hpp).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "l2f/dds/entity.hpp"
#include "l2f/evaluator/benchmark.hpp"

namespace l2f::evaluator {

struct FollowOptions {
  std::string run_directory;
  // This evaluator's id in the status and metrics topics (several may follow one run, e.g. a
  // hover and a tracking benchmark); every line of evaluations.jsonl names it.
  std::string evaluator_id = "0";
  // Training steps between two evaluated versions (0: every version).
  std::uint64_t every_steps = 20000;
  // The benchmark run on each version; its environment comes from the learner's run
  // configuration, not from the evaluator's own. Its seed should be the validation seed
  // (selection.hpp) when the evaluator keeps the best policy.
  BenchmarkOptions benchmark;
  // Hover only: keep <run_dir>/best_policy.pb, the best version evaluated (selection.hpp).
  bool keep_best = true;
};

// Runs until `stop`; returns the number of evaluations done.
std::uint64_t follow(const dds::Participant& participant, const FollowOptions& options,
                     const std::atomic<bool>& stop);

}  // namespace l2f::evaluator
