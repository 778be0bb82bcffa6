// deploy/train.sh, the main job, end to end on loopback with the CI-sized config: learner, two
// actors, the evaluator and the monitors as processes; then --resume of the same run directory.
// Asserts what the run really left behind (files, what the metrics topic carried, a policy that
// verifies, a checkpoint at the step target) and that every started process is gone.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>

#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/curve.hpp"
#include "l2f/policy.hpp"
#include "../support/child_process.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr const char* kDomain = "152";

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs deploy/train.sh with `args`; on a hang it is interrupted (its trap stops every process).
int run_train_script(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> argv{"/bin/bash", std::string(L2F_SOURCE_DIR) + "/deploy/train.sh"};
  argv.insert(argv.end(), args.begin(), args.end());
  l2f::test::ChildProcess script(argv, log.string());
  if (auto code = script.wait(240s)) return *code;
  script.signal(SIGINT);
  if (auto code = script.wait(60s)) return 1000 + *code;
  return -1;
}

// The pids the start scripts recorded are removed by stop.sh; a leftover file is a process
// that was not stopped (or a stale record).
std::vector<std::string> leftover_pid_files(const fs::path& run_dir) {
  std::vector<std::string> left;
  if (!fs::exists(run_dir / "pids")) return left;
  for (const auto& entry : fs::directory_iterator(run_dir / "pids")) left.push_back(entry.path().filename().string());
  return left;
}

// Processes whose command line names `run_dir` (every process the scripts start does): none
// may outlive the script.
std::vector<std::string> processes_of(const fs::path& run_dir) {
  std::vector<std::string> found;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string pid = entry.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos || pid == std::to_string(::getpid())) continue;
    std::string cmdline = read_text(entry.path() / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find(run_dir.string()) != std::string::npos) found.push_back(pid + ": " + cmdline);
  }
  return found;
}

class TrainScript : public ::testing::Test {
 protected:
  void SetUp() override {
    // train.sh makes the run directory itself; its output goes beside it.
    run_dir_ = fs::path(l2f::test::scratch_directory("l2f-train-script")) / "run";
    // The build is what ctest runs from; train.sh's setup step would rebuild it under our feet.
    ::setenv("L2F_SKIP_SETUP", "1", 1);
    ::setenv("L2F_BIN", L2F_BIN_DIR, 1);
    ::setenv("L2F_DOMAIN_ID", kDomain, 1);
    ::unsetenv("CYCLONEDDS_URI");  // the scripts must choose loopback.xml themselves
  }
  fs::path run_dir_;
};

TEST_F(TrainScript, TrainsReportsStopsEverythingAndResumes) {
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const int code = run_train_script({"--config", config, "--steps", "20000", "--actors", "2", "--envs", "2",
                                     "--every-steps", "5000", "--run-dir", run_dir_.string()},
                                    run_dir_.string() + ".log");
  ASSERT_EQ(code, 0) << "train.sh exit code; its output:\n" << read_text(run_dir_.string() + ".log");

  for (const char* file : {"config.textproto", "policy.pb", "checkpoint.pb", "eval.json", "metrics.jsonl",
                           "status.jsonl", "curve.jsonl", "curve.csv", "monitor.txt", "logs/learner.log", "logs/actor-0.log", "logs/actor-1.log", "logs/evaluator.log"})
    EXPECT_TRUE(fs::exists(run_dir_ / file)) << file << " missing in " << run_dir_;
  EXPECT_TRUE(leftover_pid_files(run_dir_).empty()) << "a started process was not stopped: "
                                                    << ::testing::PrintToString(leftover_pid_files(run_dir_));
  EXPECT_TRUE(processes_of(run_dir_).empty()) << ::testing::PrintToString(processes_of(run_dir_));
  EXPECT_EQ(read_text(run_dir_ / "config.textproto"), read_text(config)) << "the run keeps the config it used";
  // The end of run handshake: actors stop on the learner's "finished" heartbeat, and the learner
  // then leaves DDS with a normal teardown.
  for (const char* actor : {"logs/actor-0.log", "logs/actor-1.log"})
    EXPECT_NE(read_text(run_dir_ / actor).find("the learner finished the run"), std::string::npos) << actor;
  EXPECT_NE(read_text(run_dir_ / "logs/learner.log").find("no actor left: leaving DDS"), std::string::npos);

  // What the metrics topic carried, as the JSON monitor wrote it: every line parses, and the
  // learner's and both actors' samples are among them.
  std::set<std::string> sources;
  double learner_steps = 0;
  std::ifstream metrics(run_dir_ / "metrics.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(metrics, line)) {
    if (line.empty()) continue;
    const auto j = nlohmann::json::parse(line, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "metrics.jsonl line " << lines + 1 << " is not JSON: " << line;
    ++lines;
    const auto role = j.value("role", std::string()), id = j.value("id", std::string());
    sources.insert(role + "/" + id);
    if (role == "learner" && j.contains("values") && j["values"].contains("steps_ingested"))
      learner_steps = std::max(learner_steps, j["values"]["steps_ingested"].get<double>());
  }
  EXPECT_GT(lines, 0);
  for (const char* source : {"learner/0", "actor/0", "actor/1"})
    EXPECT_TRUE(sources.count(source)) << source << " never appeared in metrics.jsonl; seen "
                                       << ::testing::PrintToString(sources);
  EXPECT_EQ(learner_steps, 20000) << "steps ingested, as the learner's last metrics sample said";

  // metrics.jsonl holds metrics only; heartbeats are in status.jsonl.
  EXPECT_EQ(read_text(run_dir_ / "metrics.jsonl").find("\"topic\":\"status\""), std::string::npos);
  EXPECT_NE(read_text(run_dir_ / "status.jsonl").find("\"topic\":\"status\""), std::string::npos);
  // The learning curve has l2f-train's schema (l2f/learner/curve.hpp) and reaches the target.
  {
    std::ifstream csv(run_dir_ / "curve.csv");
    std::string header_line, row, last_row;
    std::getline(csv, header_line);
    std::string expected_header;
    for (const auto& c : l2f::learner::curve_columns()) expected_header += (expected_header.empty() ? "" : ",") + c;
    EXPECT_EQ(header_line, expected_header);
    int rows = 0;
    while (std::getline(csv, row)) last_row = row, ++rows;
    EXPECT_GT(rows, 0) << "no curve rows";
    EXPECT_EQ(last_row.substr(0, last_row.find(',')), "20000") << "the curve's last step: " << last_row;
    std::ifstream jsonl(run_dir_ / "curve.jsonl");
    std::string first;
    std::getline(jsonl, first);
    const auto j = nlohmann::json::parse(first);
    for (const auto& c : l2f::learner::curve_columns()) EXPECT_TRUE(j.contains(c)) << c << " missing: " << first;
    // The learner's own diagnostics, as it published them once its critics trained.
    std::string last = first;
    for (std::string line; std::getline(jsonl, line);) last = line;
    const auto end = nlohmann::json::parse(last);
    EXPECT_TRUE(end["start_q_mean"].is_number() && end["actor_saturation"].is_number()) << "last curve record: " << last;
  }
  // What the user saw: a line per phase and the progress line (plain lines: not a terminal).
  const std::string output = read_text(run_dir_.string() + ".log");
  for (const char* part : {"train: run directory", "train: starting the learner", "/20000 (", "steps/s", "ETA",
                           "validation survival", "train: final evaluation", "last policy (version ",
                           "delivered best_policy.pb (version ", "train: done"})
    EXPECT_NE(output.find(part), std::string::npos) << "'" << part << "' missing in the output:\n" << output;

  const auto snapshot = l2f::policy::load_snapshot((run_dir_ / "policy.pb").string());
  EXPECT_NO_THROW(l2f::policy::verify_snapshot(snapshot));
  EXPECT_EQ(snapshot.training_step(), 20000u);
  const auto header = l2f::learner::read_checkpoint((run_dir_ / "checkpoint.pb").string(), nullptr);
  EXPECT_EQ(header.service().inserted_steps(), 20000u);
  EXPECT_EQ(header.service().sequence_gaps(), 0u);

  const auto eval = nlohmann::json::parse(read_text(run_dir_ / "eval.json"));
  for (const char* key : {"survival_rate", "mean_episode_steps", "position_rmse_m", "final_position_error_m"})
    EXPECT_TRUE(eval.contains(key)) << key << " missing in eval.json";
  EXPECT_GE(eval["survival_rate"].get<double>(), 0.0);
  EXPECT_LE(eval["survival_rate"].get<double>(), 1.0);
  EXPECT_GT(eval["mean_episode_steps"].get<double>(), 0.0);
  EXPECT_EQ(eval["seed"].get<int>(), 0) << "eval.json is not on the FACTS section 9 test starts";

  // The delivered policy is the best the live evaluator validated (seed 1, never the test
  // starts), the final policy included; eval-final-policy.json tests the final one.
  for (const char* file : {"best_policy.pb", "best_policy.json", "eval-final-policy.json", "evaluations.jsonl"})
    ASSERT_TRUE(fs::exists(run_dir_ / file)) << file << " missing in " << run_dir_;
  const auto best = nlohmann::json::parse(read_text(run_dir_ / "best_policy.json"));
  const auto best_snapshot = l2f::policy::load_snapshot((run_dir_ / "best_policy.pb").string());
  EXPECT_EQ(best_snapshot.policy_version(), best["policy_version"].get<std::uint64_t>());
  EXPECT_EQ(best_snapshot.run_id(), snapshot.run_id());
  EXPECT_EQ(eval["policy"]["policy_version"].get<std::uint64_t>(), best_snapshot.policy_version());
  EXPECT_EQ(eval["selection"]["policy_file"].get<std::string>(), "best_policy.pb");
  const auto final_eval = nlohmann::json::parse(read_text(run_dir_ / "eval-final-policy.json"));
  EXPECT_EQ(final_eval["policy"]["policy_version"].get<std::uint64_t>(), snapshot.policy_version());
  // Every validation of the run: the live evaluator's (how many depends on how soon it joined
  // this 0.2 s run) and finish-run's of the final policy.
  std::ifstream evaluations(run_dir_ / "evaluations.jsonl");
  int final_validations = 0;
  while (std::getline(evaluations, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j["evaluator_id"] == "finish-run") {
      ++final_validations;
      EXPECT_EQ(j["policy_version"].get<std::uint64_t>(), snapshot.policy_version()) << line;
    }
    EXPECT_EQ(j["seed"].get<int>(), 1) << "a validation on other than the validation starts: " << line;
    EXPECT_GE(best["validation"]["survival_rate"].get<double>(), j["survival_rate"].get<double>())
        << "best_policy.json is not the best validated: " << line;
  }
  EXPECT_EQ(final_validations, 1) << "validations of the final policy by finish-run in evaluations.jsonl";

  // --resume continues the same run to a larger target with the stored config.
  const int resumed = run_train_script({"--resume", run_dir_.string(), "--steps", "30000", "--no-evaluator"},
                                       run_dir_.string() + ".resume.log");
  ASSERT_EQ(resumed, 0) << "train.sh --resume exit code; its output:\n"
                        << read_text(run_dir_.string() + ".resume.log");
  const auto after = l2f::learner::read_checkpoint((run_dir_ / "checkpoint.pb").string(), nullptr);
  EXPECT_EQ(after.service().inserted_steps(), 30000u);
  EXPECT_EQ(after.service().run_id(), header.service().run_id()) << "a resume continues the run, not a new one";
  EXPECT_GT(after.service().policy_version(), header.service().policy_version()) << "versions never go back";
  EXPECT_EQ(after.service().sequence_gaps(), 0u);
  EXPECT_TRUE(leftover_pid_files(run_dir_).empty());
}

// Ctrl-C: the script stops every process, the learner leaves a checkpoint, and --resume goes on.
TEST_F(TrainScript, InterruptLeavesAResumableCheckpoint) {
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string log = run_dir_.string() + ".log";
  std::vector<std::string> argv{"/bin/bash", std::string(L2F_SOURCE_DIR) + "/deploy/train.sh", "--config", config,
                                "--steps", "5000000", "--no-evaluator", "--run-dir", run_dir_.string()};
  l2f::test::ChildProcess script(argv, log);
  // Wait for training to be under way: the first periodic checkpoint (every 10,000 steps).
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  while (read_text(run_dir_ / "logs/learner.log").find("checkpoint ") == std::string::npos) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "no progress; output:\n" << read_text(log);
    ASSERT_TRUE(script.running()) << "train.sh ended early:\n" << read_text(log);
    std::this_thread::sleep_for(100ms);
  }
  script.signal(SIGINT);
  const auto code = script.wait(90s);
  ASSERT_TRUE(code.has_value()) << "train.sh did not stop after SIGINT:\n" << read_text(log);
  EXPECT_EQ(*code, 130) << read_text(log);
  EXPECT_TRUE(leftover_pid_files(run_dir_).empty()) << ::testing::PrintToString(leftover_pid_files(run_dir_));
  EXPECT_TRUE(processes_of(run_dir_).empty()) << "left running after Ctrl-C: "
                                              << ::testing::PrintToString(processes_of(run_dir_));
  ASSERT_TRUE(fs::exists(run_dir_ / "checkpoint.pb")) << "no checkpoint after Ctrl-C:\n" << read_text(log);
  const auto header = l2f::learner::read_checkpoint((run_dir_ / "checkpoint.pb").string(), nullptr);
  const std::uint64_t stopped_at = header.service().inserted_steps();
  EXPECT_GE(stopped_at, 10000u);
  EXPECT_LT(stopped_at, 5000000u);
  EXPECT_NE(read_text(log).find("resume with: deploy/train.sh --resume"), std::string::npos) << read_text(log);

  const std::uint64_t target = stopped_at + 5000;
  const int resumed = run_train_script({"--resume", run_dir_.string(), "--steps", std::to_string(target),
                                        "--no-evaluator"},
                                       run_dir_.string() + ".resume.log");
  ASSERT_EQ(resumed, 0) << read_text(run_dir_.string() + ".resume.log");
  const auto after = l2f::learner::read_checkpoint((run_dir_ / "checkpoint.pb").string(), nullptr);
  EXPECT_EQ(after.service().inserted_steps(), target);
  EXPECT_EQ(after.service().sequence_gaps(), 0u);
  EXPECT_TRUE(processes_of(run_dir_).empty()) << ::testing::PrintToString(processes_of(run_dir_));
}

// The final evaluation runs while the learner writes its checkpoint.pb: once the learner's
// final-policy marker is there, train.sh evaluates without waiting for its exit. The learner here
// is a stand-in that writes a trained policy.pb and the marker, then "writes its checkpoint" until
// eval.json exists, and fails (exit 7) when it has not appeared within 60 s: a loaded CI machine
// runs the scripts slowly, and a train.sh that waits for the learner's exit fails after the minute.
TEST_F(TrainScript, FinalEvaluationRunsWhileTheLearnerWritesItsCheckpoint) {
  const fs::path bin = fs::path(l2f::test::scratch_directory("l2f-train-script-bin"));
  for (const auto& entry : fs::directory_iterator(L2F_BIN_DIR))
    if (entry.path().filename() != "l2f-learner") fs::create_symlink(entry.path(), bin / entry.path().filename());
  {
    std::ofstream learner(bin / "l2f-learner");
    learner << "#!/bin/bash\n"
            << "while [[ $# -gt 0 ]]; do [[ $1 == --run-dir ]] && d=$2; shift; done\n"
            << "cp '" << L2F_TEST_DATA_DIR << "/follower/precise-seed0.pb' \"$d/policy.pb\"\n"
            << "echo 'policy_version 1 training_step 1000' > \"$d/final-policy.ready\"\n"
            << "for i in $(seq 1200); do\n"
            << "  [[ -f \"$d/eval.json\" ]] && { echo 'eval.json before the learner exited'; exit 0; }\n"
            << "  sleep 0.05\n"
            << "done\n"
            << "echo 'no eval.json within 60 s' >&2; exit 7\n";
  }
  fs::permissions(bin / "l2f-learner", fs::perms::owner_all);
  ::setenv("L2F_BIN", bin.c_str(), 1);
  const std::string config = std::string(L2F_SOURCE_DIR) + "/deploy/configs/precise.textproto";
  const std::string log = run_dir_.string() + ".log";
  const int code = run_train_script({"--config", config, "--steps", "1000", "--run-dir", run_dir_.string()}, log);
  ::setenv("L2F_BIN", L2F_BIN_DIR, 1);
  ASSERT_EQ(code, 0) << read_text(log) << read_text(run_dir_ / "logs/learner.log");
  EXPECT_NE(read_text(run_dir_ / "logs/learner.log").find("eval.json before the learner exited"), std::string::npos)
      << read_text(run_dir_ / "logs/learner.log");
  EXPECT_NE(read_text(log).find("delivered "), std::string::npos) << read_text(log);
  EXPECT_TRUE(processes_of(run_dir_).empty()) << ::testing::PrintToString(processes_of(run_dir_));
  EXPECT_TRUE(leftover_pid_files(run_dir_).empty()) << ::testing::PrintToString(leftover_pid_files(run_dir_));
}

}  // namespace
