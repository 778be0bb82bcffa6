// Which policy a run delivers. TD3 on the constant reward does not improve monotonically: a
// run's hover survival can swing between 0 and 1 within 50,000 steps (measured with the live
// evaluator every 10,000 steps, see the issue-4 note), so the last policy is a lottery among
// the states the training passes through. Like an evaluation callback that keeps the best
// model, the run therefore keeps the policy that did best on *validation* starts, and its
// reported evaluation (eval.json) is a FACTS.md section 9 evaluation on the *test* starts, which
// played no part in the choice:
//   - validation: the hover protocol with seed kValidationSeed (1): 100 other starts;
//   - test: the hover protocol with the FACTS section 9 seed 0.
// Files in the run directory:
//   best_policy.pb    the best validated policy snapshot so far (l2f/file_io.hpp writes);
//   best_policy.json  what chose it: run id, version, training step and its validation result,
//                     the rule, the highest validation survival the run has seen, and the
//                     run's survival floors with whether the kept version reaches them;
//   eval.json         the test evaluation of the delivered policy, with a "selection" block;
//   eval-final-policy.json  the test evaluation of the learner's last policy (policy.pb);
//   best_policy.lock  the lock file of the keepers (see BestPolicyKeeper).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "l2f/evaluator/benchmark.hpp"
#include "config.pb.h"
#include "policy.pb.h"

namespace l2f::evaluator {

// Seed of the validation starts; Rng::derived(1, i) never meets Rng::derived(0, j) (the test
// starts), so the chosen policy's test evaluation is on starts it was not chosen on.
inline constexpr std::uint64_t kValidationSeed = 1;

// The four figures of a hover result that summaries carry (FACTS.md section 9's evaluation).
inline constexpr std::array<const char*, 4> kHoverFigures = {"survival_rate", "mean_episode_steps", "position_rmse_m",
                                                              "final_position_error_m"};

// True when hover result `candidate` is strictly better than `incumbent`:
//   - a survival_rate more than one episode (1 / the incumbent's "episodes") higher wins, more
//     than one episode lower loses;
//   - within one episode, the lower final_position_error_m wins, then the higher survival_rate:
//     one validation episode is below what separates policies on other starts (a policy at
//     0.99 on the validation starts gives 0.99-1.00 on the test starts), and the bar measures
//     precision by the final error;
//   - a candidate more than one episode below `highest_survival_rate` (the best the run has
//     seen) never wins, so that replacements within one episode cannot drift down;
//   - then the higher mean_episode_steps, then the lower position_rmse_m.
// A missing or non-finite value counts as worst. The two-argument form takes the incumbent's
// survival as the highest seen.
bool better_validation(const nlohmann::json& candidate, const nlohmann::json& incumbent,
                       double highest_survival_rate);
bool better_validation(const nlohmann::json& candidate, const nlohmann::json& incumbent);

// The survival floors of a run's selection (config.proto SelectionConfig; 0 sets none).
struct SurvivalFloors {
  double environment = 0;  // min_survival_rate: the environment's airframe
  double airframes = 0;    // min_airframe_survival_rate: each of selection.validation_airframes
  bool any() const { return environment > 0 || airframes > 0; }
};
SurvivalFloors survival_floors(const config::SelectionConfig& selection);

// True when validation result `result` (run_validation's) reaches every floor: its environment
// airframe's survival (environment_survival_rate, or survival_rate without validation
// airframes) and the survival of each listed validation airframe. A missing figure does not
// reach a floor that is set.
bool reaches_floors(const nlohmann::json& result, const SurvivalFloors& floors);

// better_validation under survival floors: a candidate that reaches them beats an incumbent
// that does not and loses to none that does not; when both reach them the lower
// final_position_error_m wins, then the higher survival_rate, the longer flights, the lower
// RMSE; when neither does, the rule above (with `highest_survival_rate`). Without floors it is
// the rule above.
bool better_validation(const nlohmann::json& candidate, const nlohmann::json& incumbent,
                       double highest_survival_rate, const SurvivalFloors& floors);

// The validation of `snapshot` for run `run`: the hover benchmark of `validation` (seed,
// episodes) on the run's environment and, when run.selection() names validation airframes, on
// each of them too (the same starts and disturbances, the airframe's dynamics). With airframes
// the result is the environment's, with survival_rate and mean_episode_steps replaced by their
// lowest over every airframe flown, environment_survival_rate keeping the environment's own,
// and "airframes" listing each one's figures. Without, it is run_benchmark's result.
nlohmann::json run_validation(const policy::PolicySnapshot& snapshot, const BenchmarkOptions& validation,
                              const config::RunConfig& run);

// Keeps best_policy.pb / best_policy.json of one run directory. A keeper built on a directory
// that already holds them for the same run id continues from them (a resumed run, a restarted
// evaluator); files of another run, unreadable files, or a best_policy.pb that is not the
// version best_policy.json names are reported (log warning) and replaced by the next offer.
// Keepers of several processes may share a directory: each offer compares against the files
// as they are, under an exclusive lock on best_policy.lock. A kept result on other validation
// starts (seed or episode count) does not compare and is replaced (log warning).
class BestPolicyKeeper {
 public:
  // `floors`: the run's survival floors (survival_floors(run_config.selection())), which
  // every offer is compared under and best_policy.json records.
  BestPolicyKeeper(std::string run_directory, std::string run_id, SurvivalFloors floors = {});

  // Offers a verified snapshot of this run with its hover validation result (run_benchmark
  // JSON). Saves it when it beats the kept one (better_validation) and returns true.
  // Throws std::invalid_argument for a snapshot of another run or a result that is not a hover
  // result; I/O errors throw (l2f::AtomicWriteError, policy::SnapshotError), the old files stay.
  bool offer(const policy::PolicySnapshot& snapshot, const nlohmann::json& validation);

  // The content of best_policy.json, if a policy is kept.
  const std::optional<nlohmann::json>& best() const { return best_; }
  std::string policy_path() const;
  std::string record_path() const;

 private:
  // Reads the record and snapshot from disk into best_ (empty when absent or not trusted).
  void reload(bool report);

  std::string run_directory_, run_id_;
  SurvivalFloors floors_;
  std::optional<nlohmann::json> best_;
};

// A run's evaluations.jsonl: every validation of the run, one JSON line each (the live
// evaluators' and finish_run's). Several evaluators of one run may share it: each line goes out
// in one write() on an O_APPEND descriptor, so lines of different processes never interleave.
class EvaluationLog {
 public:
  // Opens (creates) <run_directory>/evaluations.jsonl; throws naming it when it cannot.
  explicit EvaluationLog(const std::string& run_directory);
  ~EvaluationLog();
  EvaluationLog(const EvaluationLog&) = delete;
  EvaluationLog& operator=(const EvaluationLog&) = delete;
  // A short write is logged, not thrown: the evaluations go on.
  void append(const nlohmann::json& result);

 private:
  int fd_;
};

// Names what an evaluation line of evaluations.jsonl refers to: the policy's training step and
// version, and the evaluator that made it.
void tag_evaluation(nlohmann::json& result, const policy::PolicySnapshot& snapshot, const std::string& evaluator_id);

struct RunResultOptions {
  // false: deliver the final policy (policy.pb) whatever the validation says.
  bool select_best = true;
  std::uint64_t validation_seed = kValidationSeed;
  std::uint64_t test_seed = 0;
  int episodes = 100;
};

// The last step of a run (deploy/train.sh): validates <run_dir>/policy.pb, appends that
// validation to the run's evaluations.jsonl (evaluator_id "finish-run") and offers it to the
// keeper, evaluates the delivered policy and the final policy on the test starts, writes
// eval.json and eval-final-policy.json, and returns eval.json's content. The environment is the
// run's (<run_dir>/config.textproto). Throws with the file and the reason when policy.pb or the
// configuration is missing or corrupt.
nlohmann::json finish_run(const std::string& run_directory, const RunResultOptions& options);

}  // namespace l2f::evaluator
