// The policy a run delivers (evaluator/include/l2f/evaluator/selection.hpp).
#include "l2f/evaluator/selection.hpp"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "l2f/file_io.hpp"
#include "l2f/config.hpp"
#include "l2f/policy.hpp"

namespace l2f::evaluator {

namespace {

double number_or(const nlohmann::json& j, const char* key, double fallback) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number()) return fallback;
  const double v = j[key].get<double>();
  return std::isfinite(v) ? v : fallback;
}

bool is_hover_result(const nlohmann::json& j) {
  return j.is_object() && j.value("benchmark", "") == "hover" && j.contains("survival_rate") &&
         j["survival_rate"].is_number();
}

// The numbers of a hover result that a reader of the selection needs.
nlohmann::json summary(const nlohmann::json& result) {
  nlohmann::json s;
  for (const char* key : {"benchmark", "seed", "episodes", "survival_rate", "mean_episode_steps", "position_rmse_m",
                          "final_position_error_m", "environment_survival_rate", "airframes"})
    if (result.contains(key)) s[key] = result[key];
  return s;
}

// The highest validation survival the run has seen (kept in best_policy.json); records of
// earlier versions, without the field, count their own policy's survival.
double highest_survival_rate(const nlohmann::json& record) {
  const double own = record.contains("validation")
                         ? number_or(record["validation"], "survival_rate", -std::numeric_limits<double>::infinity())
                         : -std::numeric_limits<double>::infinity();
  return std::max(own, number_or(record, "highest_validation_survival_rate", own));
}

constexpr const char* kSelectionRule =
    "highest validation survival_rate, where it differs by more than one episode; within one episode the lowest "
    "final_position_error_m (never below the highest survival seen less one episode); then mean_episode_steps, "
    "then lowest position_rmse_m";

constexpr const char* kFloorsRule =
    "versions reaching the survival floors (survival_floors) first, among them the lowest final_position_error_m; "
    "below the floors: ";

// One validation episode of `validation`'s, and a little more so that 0.99 against 1.00 of 100
// episodes is within it whatever the rounding of the two rates.
double survival_tolerance(const nlohmann::json& validation) {
  const double episodes = number_or(validation, "episodes", 0.0);
  return episodes >= 1.0 ? 1.0 / episodes + 1e-9 : 0.0;
}

// The last keys of every rule: among equal survival and precision, the longer flights (a
// policy that falls at once has a small RMSE), then the lower RMSE.
bool longer_then_lower_rmse(const nlohmann::json& candidate, const nlohmann::json& incumbent) {
  const double l_new = number_or(candidate, "mean_episode_steps", -std::numeric_limits<double>::infinity()),
               l_old = number_or(incumbent, "mean_episode_steps", -std::numeric_limits<double>::infinity());
  if (l_new != l_old) return l_new > l_old;
  const double inf = std::numeric_limits<double>::infinity();
  return number_or(candidate, "position_rmse_m", inf) < number_or(incumbent, "position_rmse_m", inf);
}

// Where survival does not decide: the lower final_position_error_m, then the higher
// survival_rate, then longer_then_lower_rmse.
bool more_precise_then_surviving(const nlohmann::json& candidate, const nlohmann::json& incumbent) {
  const double inf = std::numeric_limits<double>::infinity();
  const double e_new = number_or(candidate, "final_position_error_m", inf),
               e_old = number_or(incumbent, "final_position_error_m", inf);
  if (e_new != e_old) return e_new < e_old;
  const double s_new = number_or(candidate, "survival_rate", -inf), s_old = number_or(incumbent, "survival_rate", -inf);
  if (s_new != s_old) return s_new > s_old;
  return longer_then_lower_rmse(candidate, incumbent);
}

// Survival rates are counts over episodes: a floor is reached up to rounding.
constexpr double kFloorRounding = 1e-9;

void write_json(const std::string& path, const nlohmann::json& j) { write_file_atomically(path, j.dump() + "\n"); }

// An exclusive advisory lock (flock) on a file, held for the object's lifetime; released by the
// kernel also when the process dies.
class FileLock {
 public:
  explicit FileLock(const std::string& path) : fd_(::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644)) {
    if (fd_ < 0) throw std::runtime_error("cannot open lock file " + path + ": " + std::strerror(errno));
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd_);
      throw std::runtime_error("cannot lock " + path + ": " + why);
    }
  }
  ~FileLock() { ::close(fd_); }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_;
};

}  // namespace

bool better_validation(const nlohmann::json& candidate, const nlohmann::json& incumbent,
                       double highest_survival_rate) {
  const double worst = -std::numeric_limits<double>::infinity();
  const double s_new = number_or(candidate, "survival_rate", worst), s_old = number_or(incumbent, "survival_rate", worst);
  const double tolerance = survival_tolerance(incumbent);
  // Survival first, where it differs by more than one episode. The bound on the highest
  // survival seen keeps a chain of equal-within-one-episode replacements from drifting down.
  if (s_new < highest_survival_rate - tolerance) return false;
  if (std::abs(s_new - s_old) > tolerance || !std::isfinite(s_new) || !std::isfinite(s_old)) {
    if (s_new != s_old) return s_new > s_old;
  } else {
    // Within one episode, survival no longer separates the policies (the test starts move it
    // by more than that): the more precise hover wins, measured as the bar measures it.
    return more_precise_then_surviving(candidate, incumbent);
  }
  return longer_then_lower_rmse(candidate, incumbent);
}

bool better_validation(const nlohmann::json& candidate, const nlohmann::json& incumbent) {
  return better_validation(candidate, incumbent,
                           number_or(incumbent, "survival_rate", -std::numeric_limits<double>::infinity()));
}

SurvivalFloors survival_floors(const config::SelectionConfig& selection) {
  return {selection.min_survival_rate(), selection.min_airframe_survival_rate()};
}

bool reaches_floors(const nlohmann::json& result, const SurvivalFloors& floors) {
  const double worst = -std::numeric_limits<double>::infinity();
  if (floors.environment > 0) {
    const double own = number_or(result, "environment_survival_rate", number_or(result, "survival_rate", worst));
    if (own < floors.environment - kFloorRounding) return false;
  }
  if (floors.airframes > 0) {
    // run_validation's list: the environment's entry first, then each validation airframe.
    if (!result.is_object() || !result.contains("airframes") || !result["airframes"].is_array()) return false;
    bool any_airframe = false;
    for (const auto& airframe : result["airframes"]) {
      if (airframe.is_object() && airframe.value("airframe", "") == "environment") continue;
      any_airframe = true;
      if (number_or(airframe, "survival_rate", worst) < floors.airframes - kFloorRounding) return false;
    }
    if (!any_airframe) return false;
  }
  return true;
}

bool better_validation(const nlohmann::json& candidate, const nlohmann::json& incumbent,
                       double highest_survival_rate, const SurvivalFloors& floors) {
  if (!floors.any()) return better_validation(candidate, incumbent, highest_survival_rate);
  const bool candidate_reaches = reaches_floors(candidate, floors), incumbent_reaches = reaches_floors(incumbent, floors);
  if (candidate_reaches != incumbent_reaches) return candidate_reaches;
  if (!candidate_reaches) return better_validation(candidate, incumbent, highest_survival_rate);
  // Both fly well enough everywhere: the more precise hover wins, as the bar measures it.
  return more_precise_then_surviving(candidate, incumbent);
}

nlohmann::json run_validation(const policy::PolicySnapshot& snapshot, const BenchmarkOptions& validation,
                              const config::RunConfig& run) {
  BenchmarkOptions options = validation;
  options.environment = run.environment();
  nlohmann::json result = run_benchmark(snapshot, options);
  const auto& extra = run.selection().validation_airframes();
  if (extra.empty()) return result;
  const double worst = -std::numeric_limits<double>::infinity();
  const auto figures = [](const std::string& name, const nlohmann::json& r) {
    nlohmann::json f = {{"airframe", name}};
    for (const char* key : kHoverFigures)
      if (r.contains(key)) f[key] = r[key];
    return f;
  };
  nlohmann::json airframes = nlohmann::json::array({figures("environment", result)});
  double lowest_survival = number_or(result, "survival_rate", worst);
  double shortest = number_or(result, "mean_episode_steps", worst);
  for (int i = 0; i < extra.size(); ++i) {
    BenchmarkOptions flown = options;
    *flown.environment.mutable_dynamics() = extra[i];
    const nlohmann::json r = run_benchmark(snapshot, flown);
    airframes.push_back(figures("selection.validation_airframes[" + std::to_string(i) + "]", r));
    lowest_survival = std::min(lowest_survival, number_or(r, "survival_rate", worst));
    shortest = std::min(shortest, number_or(r, "mean_episode_steps", worst));
  }
  result["environment_survival_rate"] = result["survival_rate"];
  result["survival_rate"] = lowest_survival;
  result["mean_episode_steps"] = shortest;
  result["airframes"] = std::move(airframes);
  return result;
}

BestPolicyKeeper::BestPolicyKeeper(std::string run_directory, std::string run_id, SurvivalFloors floors)
    : run_directory_(std::move(run_directory)), run_id_(std::move(run_id)), floors_(floors) {
  const FileLock lock(run_directory_ + "/best_policy.lock");
  reload(/*report=*/true);
  if (best_)
    spdlog::info("continuing from the kept best policy: version {} at step {}, validation survival_rate {}",
                 (*best_)["policy_version"].get<std::uint64_t>(), (*best_)["training_step"].get<std::uint64_t>(),
                 (*best_)["validation"]["survival_rate"].dump());
}

void BestPolicyKeeper::reload(bool report) {
  best_.reset();
  if (!std::filesystem::exists(record_path())) return;
  try {
    const auto text = read_file(record_path());
    if (!text) throw std::runtime_error(std::string("cannot read it: ") + std::strerror(errno));
    nlohmann::json record = nlohmann::json::parse(*text);
    const std::string recorded_run = record.value("run_id", "");
    if (recorded_run != run_id_)
      throw std::runtime_error("it belongs to run '" + recorded_run + "', not '" + run_id_ + "'");
    if (!record.contains("validation") || !is_hover_result(record["validation"]))
      throw std::runtime_error("it has no hover validation result");
    const auto snapshot = policy::load_snapshot(policy_path());
    if (snapshot.policy_version() != record.value("policy_version", std::uint64_t{0}) || snapshot.run_id() != run_id_)
      throw std::runtime_error("best_policy.pb is version " + std::to_string(snapshot.policy_version()) +
                               " of run '" + snapshot.run_id() + "'");
    best_ = std::move(record);
  } catch (const std::exception& e) {
    if (report) spdlog::warn("{} is not used ({}); the next validated policy replaces it", record_path(), e.what());
  }
}

std::string BestPolicyKeeper::policy_path() const { return run_directory_ + "/best_policy.pb"; }
std::string BestPolicyKeeper::record_path() const { return run_directory_ + "/best_policy.json"; }

bool BestPolicyKeeper::offer(const policy::PolicySnapshot& snapshot, const nlohmann::json& validation) {
  if (snapshot.run_id() != run_id_)
    throw std::invalid_argument("BestPolicyKeeper: snapshot of run '" + snapshot.run_id() + "' offered to run '" +
                                run_id_ + "'");
  if (!is_hover_result(validation))
    throw std::invalid_argument("BestPolicyKeeper: the validation result is not a hover benchmark result");
  // Several keepers may share the run directory (two hover evaluators, the live one and
  // finish_run at the end of a run): compare against what is on disk now, under the lock.
  const FileLock lock(run_directory_ + "/best_policy.lock");
  reload(/*report=*/false);
  // Results on other starts (another validation seed or episode count) do not compare.
  if (best_ && ((*best_)["validation"].value("seed", std::uint64_t{0}) != validation.value("seed", std::uint64_t{0}) ||
                (*best_)["validation"].value("episodes", 0) != validation.value("episodes", 0))) {
    spdlog::warn("the kept best policy (version {}) was validated on other starts ({}); version {} replaces it",
                 (*best_)["policy_version"].get<std::uint64_t>(), (*best_)["validation"].dump(),
                 snapshot.policy_version());
    best_.reset();
  }
  const double survival = number_or(validation, "survival_rate", -std::numeric_limits<double>::infinity());
  if (best_) {
    const double highest = highest_survival_rate(*best_);
    if (!better_validation(validation, (*best_)["validation"], highest, floors_)) {
      // Rejected, but a higher survival than any seen raises the bound later candidates face.
      if (survival > highest) {
        (*best_)["highest_validation_survival_rate"] = survival;
        write_json(record_path(), *best_);
      }
      return false;
    }
  }
  nlohmann::json record = {{"run_id", run_id_},
                           {"policy_version", snapshot.policy_version()},
                           {"training_step", snapshot.training_step()},
                           {"rule", floors_.any() ? std::string(kFloorsRule) + kSelectionRule : kSelectionRule},
                           {"validation", summary(validation)},
                           {"highest_validation_survival_rate",
                            best_ ? std::max(survival, highest_survival_rate(*best_)) : survival}};
  if (floors_.any()) {
    record["survival_floors"] = {{"min_survival_rate", floors_.environment},
                                 {"min_airframe_survival_rate", floors_.airframes}};
    record["reaches_survival_floors"] = reaches_floors(validation, floors_);
  }
  // The snapshot first: a crash between the two writes leaves a record naming another version,
  // which the next keeper notices (constructor) instead of trusting a wrong pair.
  policy::save_snapshot(snapshot, policy_path());
  write_json(record_path(), record);
  best_ = std::move(record);
  return true;
}

EvaluationLog::EvaluationLog(const std::string& run_directory)
    : fd_(::open((run_directory + "/evaluations.jsonl").c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644)) {
  if (fd_ < 0) throw std::runtime_error("cannot open " + run_directory + "/evaluations.jsonl: " + std::strerror(errno));
}

EvaluationLog::~EvaluationLog() { ::close(fd_); }

void EvaluationLog::append(const nlohmann::json& result) {
  const std::string line = result.dump() + "\n";
  const ssize_t n = ::write(fd_, line.data(), line.size());
  if (n != static_cast<ssize_t>(line.size()))
    spdlog::error("evaluations.jsonl: short write ({} of {} bytes): {}", n, line.size(), std::strerror(errno));
}

void tag_evaluation(nlohmann::json& result, const policy::PolicySnapshot& snapshot, const std::string& evaluator_id) {
  result["training_step"] = snapshot.training_step();
  result["policy_version"] = snapshot.policy_version();
  result["evaluator_id"] = evaluator_id;
}

nlohmann::json finish_run(const std::string& run_directory, const RunResultOptions& options) {
  const std::string config_path = run_directory + "/config.textproto";
  const auto run_config = config::load_file(config_path);
  const auto final_policy = policy::load_snapshot(run_directory + "/policy.pb");

  BenchmarkOptions benchmark;
  benchmark.benchmark = Benchmark::kHover;
  benchmark.episodes = options.episodes;
  benchmark.environment = run_config.environment();
  benchmark.record_trajectories = false;

  BenchmarkOptions validation = benchmark;
  validation.seed = options.validation_seed;
  BenchmarkOptions test = benchmark;
  test.seed = options.test_seed;
  // Trajectories stay in the delivered policy's eval.json (for the figures), as before.
  test.record_trajectories = true;

  nlohmann::json final_test = run_benchmark(final_policy, test);
  final_test["policy"]["path"] = run_directory + "/policy.pb";
  write_json(run_directory + "/eval-final-policy.json", final_test);

  nlohmann::json delivered = final_test;
  nlohmann::json selection = {{"policy_file", "policy.pb"}, {"rule", "the final policy"}};
  if (options.select_best) {
    BestPolicyKeeper keeper(run_directory, final_policy.run_id(), survival_floors(run_config.selection()));
    const nlohmann::json final_validation = run_validation(final_policy, validation, run_config);
    // The run's record of validations holds the final policy's too, also when no live
    // evaluator validated anything (a run shorter than its first join).
    nlohmann::json logged = final_validation;
    tag_evaluation(logged, final_policy, "finish-run");
    EvaluationLog(run_directory).append(logged);
    keeper.offer(final_policy, final_validation);
    const nlohmann::json& best = *keeper.best();
    selection = {{"policy_file", "best_policy.pb"},
                 {"rule", best["rule"]},
                 {"policy_version", best["policy_version"]},
                 {"training_step", best["training_step"]},
                 {"validation", best["validation"]},
                 {"final_policy_validation", summary(final_validation)}};
    if (best["policy_version"].get<std::uint64_t>() != final_policy.policy_version())
      delivered = run_benchmark(policy::load_snapshot(keeper.policy_path()), test);
    delivered["policy"]["path"] = keeper.policy_path();
  }
  selection["final_policy"] = summary(final_test);
  selection["final_policy"]["policy_version"] = final_policy.policy_version();
  selection["final_policy"]["training_step"] = final_policy.training_step();
  delivered["selection"] = std::move(selection);
  write_json(run_directory + "/eval.json", delivered);
  return delivered;
}

}  // namespace l2f::evaluator
