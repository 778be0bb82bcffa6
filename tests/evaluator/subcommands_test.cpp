// l2f-evaluator's subcommands end to end, as the built program: each does its work (hover and
// tracking write their JSON, finish-run delivers, follow evaluates the policy a learner
// publishes over DDS), each --help lists its own options only, no subcommand is a usage error,
// and every old flag form still works, gives what its subcommand form gives and names that form
// in one line on stderr, a line that itself runs.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "../support/child_process.hpp"
#include "../support/dds_policy_writer.hpp"
#include "../support/test_policy.hpp"
#include "l2f/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/learner/dds_learner.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 132;

struct Outcome {
  int status = -1;
  std::string out, err;
};

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The lines of `text` that contain `what`.
std::vector<std::string> lines_with(const std::string& text, const std::string& what) {
  std::vector<std::string> found;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.find(what) != std::string::npos) found.push_back(line);
  return found;
}

// The subcommand line an old form's note names: between the backticks, without the program.
std::string named_form(const std::string& note) {
  const auto open = note.find("`l2f-evaluator ");
  const auto close = note.rfind('`');
  if (open == std::string::npos || close <= open) return "";
  return note.substr(open + 15, close - open - 15);
}

class Subcommands : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = l2f::test::scratch_directory("l2f_subcommands_test");
    ASSERT_TRUE(fs::exists(evaluator_)) << evaluator_ << " is not built";
  }

  // Runs l2f-evaluator with `args` (a shell line), stdout and stderr apart.
  Outcome run(const std::string& args) {
    const std::string out = (dir_ / "out.txt").string(), err = (dir_ / "err.txt").string();
    const std::string line = "timeout 120 " + evaluator_ + " " + args + " > " + out + " 2> " + err + " < /dev/null";
    const int status = std::system(line.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read(out), read(err)};
  }
  // A run directory as deploy/train.sh leaves it for its final step: the config and the last policy.
  fs::path run_directory(const std::string& name) {
    const fs::path d = dir_ / name;
    fs::create_directories(d);
    fs::copy_file(small_config_, d / "config.textproto");
    l2f::policy::save_snapshot(l2f::test::small_snapshot(config(), "run-" + name, 3, 3000),
                               (d / "policy.pb").string());
    return d;
  }
  l2f::config::RunConfig config() const { return l2f::config::load_file(small_config_); }

  const std::string evaluator_ = std::string(L2F_BIN_DIR) + "/l2f-evaluator";
  const std::string small_config_ = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  fs::path dir_;
};

TEST_F(Subcommands, NoSubcommandIsAUsageErrorNamingThem) {
  const Outcome o = run("");
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find("a subcommand (hover, tracking, follow or finish-run) is required"), std::string::npos) << o.err;
  EXPECT_EQ(o.out, "");
  const Outcome mixed = run("--episodes 5 hover --controller geometric");
  EXPECT_EQ(mixed.status, 2);
  EXPECT_NE(mixed.err.find("--episodes comes before the subcommand hover"), std::string::npos) << mixed.err;
  const Outcome misplaced = run("hover --controller geometric --run-dir " + dir_.string());
  EXPECT_EQ(misplaced.status, 2) << "follow's option given to hover";
  EXPECT_NE(misplaced.err.find("--run-dir"), std::string::npos) << misplaced.err;
  EXPECT_EQ(run("hover").status, 2) << "a benchmark of nothing";
  EXPECT_EQ(run("hover --controller geometric --no-such-flag").status, 2);
}

TEST_F(Subcommands, EachHelpListsItsOwnOptionsOnly) {
  struct Case {
    std::string subcommand;
    std::vector<std::string> listed, not_listed;
  };
  const std::vector<Case> cases{
      {"hover",
       {"--policy", "--controller", "--config", "--airframe", "--episodes", "--seed", "--reference-rules",
        "--no-trajectories", "--out", "--log-level"},
       {"--interval-s", "--cycles", "--run-dir", "--every-steps", "--final-policy-only", "--follow", "--finish-run",
        "--benchmark"}},
      {"tracking",
       {"--policy", "--controller", "--config", "--airframe", "--interval-s", "--cycles", "--seed", "--out"},
       {"--episodes", "--reference-rules", "--run-dir", "--final-policy-only"}},
      {"follow",
       {"--run-dir", "--benchmark", "--every-steps", "--evaluator-id", "--domain-id", "--no-keep-best",
        "--validation-seed", "--episodes", "--interval-s", "--cycles", "--log-level"},
       {"--policy", "--controller", "--out", "--final-policy-only", "--config"}},
      {"finish-run",
       {"RUN_DIR", "--final-policy-only", "--seed", "--validation-seed", "--episodes", "--log-level"},
       {"--policy", "--controller", "--out", "--run-dir", "--interval-s"}},
  };
  for (const auto& c : cases) {
    const Outcome o = run(c.subcommand + " --help");
    EXPECT_EQ(o.status, 0) << c.subcommand << "\n" << o.err;
    EXPECT_NE(o.out.find("l2f-evaluator " + c.subcommand), std::string::npos) << o.out;
    for (const auto& option : c.listed)
      EXPECT_NE(o.out.find(option), std::string::npos) << c.subcommand << " --help misses " << option << ":\n" << o.out;
    for (const auto& option : c.not_listed)
      EXPECT_EQ(o.out.find(option), std::string::npos) << c.subcommand << " --help lists " << option << ":\n" << o.out;
  }
  const Outcome top = run("--help");
  EXPECT_EQ(top.status, 0);
  for (const char* subcommand : {"hover", "tracking", "follow", "finish-run"})
    EXPECT_NE(top.out.find(subcommand), std::string::npos) << top.out;
  for (const char* option : {"--episodes", "--interval-s", "--run-dir", "--every-steps"})
    EXPECT_EQ(top.out.find(option), std::string::npos) << "the top-level help lists the old flag " << option;
}

TEST_F(Subcommands, HoverAndTrackingWriteTheirResult) {
  const Outcome hover = run("hover --controller geometric --episodes 3 --seed 2 --no-trajectories");
  ASSERT_EQ(hover.status, 0) << hover.err;
  const auto h = nlohmann::json::parse(hover.out);
  EXPECT_EQ(h["benchmark"], "hover");
  EXPECT_EQ(h["seed"], 2);
  EXPECT_EQ(h["controller"], "geometric");
  EXPECT_FALSE(h.contains("trajectories_m")) << "--no-trajectories";
  EXPECT_NE(hover.err.find("hover benchmark of geometric: 3 episodes, evaluation seed 2"), std::string::npos)
      << hover.err;
  EXPECT_TRUE(lines_with(hover.err, "is now").empty()) << "a subcommand names no new form: " << hover.err;

  const fs::path out = dir_ / "tracking.json";
  const Outcome tracking = run("tracking --controller geometric --interval-s 15 --cycles 1 --out " + out.string());
  ASSERT_EQ(tracking.status, 0) << tracking.err;
  EXPECT_EQ(tracking.out, "") << "the JSON went to --out";
  const auto t = nlohmann::json::parse(read(out));
  EXPECT_EQ(t["benchmark"], "tracking");
  EXPECT_EQ(t["interval_s"].get<double>(), 15.0);
  EXPECT_NE(tracking.err.find("rmse_m"), std::string::npos) << tracking.err;

  // A policy snapshot flies too, and a missing one is a runtime failure.
  const fs::path run_dir = run_directory("flown");
  const Outcome policy = run("hover --policy " + (run_dir / "policy.pb").string() + " --config " + small_config_ +
                             " --episodes 2");
  ASSERT_EQ(policy.status, 0) << policy.err;
  EXPECT_EQ(nlohmann::json::parse(policy.out)["policy"]["policy_version"], 3);
  EXPECT_EQ(run("hover --policy " + (dir_ / "missing.pb").string()).status, 1);
}

TEST_F(Subcommands, OldBenchmarkFormsGiveTheSameResultAndNameTheirSubcommandLine) {
  const fs::path run_dir = run_directory("old");
  const std::string policy = (run_dir / "policy.pb").string();
  struct Case {
    std::string old_form, new_form;
  };
  const std::vector<Case> cases{
      {"--policy " + policy + " --config " + small_config_ + " --episodes 2",
       "hover --policy " + policy + " --config " + small_config_ + " --episodes 2"},
      {"--controller geometric --episodes 3 --seed 1", "hover --controller geometric --episodes 3 --seed 1"},
      {"--benchmark hover --controller geometric --episodes 2 --reference-rules --no-trajectories",
       "hover --controller geometric --episodes 2 --reference-rules --no-trajectories"},
      {"--controller geometric --benchmark tracking --interval-s 15 --cycles 1",
       "tracking --controller geometric --interval-s 15 --cycles 1"},
  };
  for (const auto& c : cases) {
    const Outcome old_outcome = run(c.old_form);
    const Outcome new_outcome = run(c.new_form);
    ASSERT_EQ(old_outcome.status, 0) << c.old_form << "\n" << old_outcome.err;
    ASSERT_EQ(new_outcome.status, 0) << c.new_form << "\n" << new_outcome.err;
    EXPECT_EQ(old_outcome.out, new_outcome.out) << c.old_form << " and " << c.new_form << " differ";
    const auto notes = lines_with(old_outcome.err, "l2f-evaluator: ");
    ASSERT_EQ(notes.size(), 1u) << c.old_form << ":\n" << old_outcome.err;
    EXPECT_NE(notes[0].find(" is now `l2f-evaluator " + c.new_form.substr(0, c.new_form.find(' '))), std::string::npos)
        << notes[0];
    const Outcome named = run(named_form(notes[0]));
    EXPECT_EQ(named.status, 0) << notes[0] << "\n" << named.err;
    EXPECT_EQ(named.out, new_outcome.out) << "the named line " << notes[0] << " gives another result";
  }
  // The old forms keep their usage errors.
  EXPECT_EQ(run("--controller geometric --benchmark circle").status, 2);
  EXPECT_EQ(run("--policy " + policy + " --controller geometric").status, 2);
  EXPECT_EQ(run("--run-dir " + dir_.string()).status, 2) << "--run-dir needs --follow";
  EXPECT_EQ(run("--policy " + (dir_ / "missing.pb").string()).status, 1);
}

TEST_F(Subcommands, FinishRunDeliversInBothForms) {
  const fs::path fresh = run_directory("fresh"), old = run_directory("old"), last = run_directory("last");
  const Outcome o = run("finish-run " + fresh.string() + " --episodes 3");
  ASSERT_EQ(o.status, 0) << o.err;
  const auto eval = nlohmann::json::parse(read(fresh / "eval.json"));
  EXPECT_EQ(eval["selection"]["policy_file"], "best_policy.pb");
  EXPECT_EQ(eval["episodes"], 3);
  EXPECT_EQ(eval["seed"], 0) << "tested on the FACTS 9 starts";
  EXPECT_TRUE(fs::exists(fresh / "eval-final-policy.json"));
  EXPECT_TRUE(fs::exists(fresh / "best_policy.pb"));
  EXPECT_EQ(lines_with(o.err, "delivered best_policy.pb (version 3").size(), 1u) << o.err;
  // The summary on standard output: both policies with the four figures of eval.json.
  const auto last_line = lines_with(o.out, "last policy (version ");
  const auto delivered_line = lines_with(o.out, "delivered best_policy.pb (version 3 at step ");
  ASSERT_EQ(last_line.size(), 1u) << o.out;
  ASSERT_EQ(delivered_line.size(), 1u) << o.out;
  const auto delivered = nlohmann::json::parse(delivered_line[0].substr(delivered_line[0].find("): ") + 3));
  for (const char* key : {"survival_rate", "mean_episode_steps", "position_rmse_m", "final_position_error_m"})
    EXPECT_EQ(delivered[key], eval[key]) << key << " of the summary line against eval.json";

  const Outcome old_outcome = run("--finish-run " + old.string() + " --episodes 3");
  ASSERT_EQ(old_outcome.status, 0) << old_outcome.err;
  const auto old_eval = nlohmann::json::parse(read(old / "eval.json"));
  for (const char* key : {"survival_rate", "mean_episode_steps", "position_rmse_m", "final_position_error_m"})
    EXPECT_EQ(old_eval[key], eval[key]) << key;
  EXPECT_EQ(old_eval["selection"]["policy_file"], "best_policy.pb");
  const auto notes = lines_with(old_outcome.err, "l2f-evaluator: ");
  ASSERT_EQ(notes.size(), 1u) << old_outcome.err;
  EXPECT_EQ(notes[0], "l2f-evaluator: --finish-run DIR is now `l2f-evaluator finish-run " + old.string() +
                          " --episodes 3`");

  const Outcome final_only = run("--finish-run " + last.string() + " --final-policy-only --episodes 3");
  ASSERT_EQ(final_only.status, 0) << final_only.err;
  EXPECT_EQ(nlohmann::json::parse(read(last / "eval.json"))["selection"]["policy_file"], "policy.pb");
  EXPECT_NE(final_only.err.find("`l2f-evaluator finish-run " + last.string() + " --final-policy-only --episodes 3`"),
            std::string::npos)
      << final_only.err;

  EXPECT_EQ(run("finish-run " + fresh.string() + " --seed 3 --validation-seed 3").status, 2);
  EXPECT_EQ(run("--finish-run " + fresh.string() + " --seed 3 --validation-seed 3").status, 2);
  EXPECT_EQ(run("finish-run " + (dir_ / "no-run").string()).status, 1);
}

// follow and --follow, each an evaluator of its own, against one stand-in learner that
// publishes the run's configuration and a policy.
TEST_F(Subcommands, FollowEvaluatesTheLearnersPolicyInBothForms) {
  const auto run_config = config();
  const l2f::dds::Participant learner(kDomain);
  const l2f::learner::RunConfigPublisher configuration(learner, "run-follow", run_config);
  l2f::test::DdsPolicyWriter policies(learner);
  policies.publish(l2f::test::small_snapshot(run_config, "run-follow", 1, 4000));

  const std::string domain = std::to_string(kDomain);
  const fs::path new_dir = dir_ / "follow-new", old_dir = dir_ / "follow-old";
  l2f::test::ChildProcess new_form({evaluator_, "follow", "--run-dir", new_dir.string(), "--domain-id", domain,
                                    "--episodes", "2", "--every-steps", "0"},
                                   (dir_ / "follow-new.log").string());
  l2f::test::ChildProcess old_form({evaluator_, "--follow", "--run-dir", old_dir.string(), "--domain-id", domain,
                                    "--episodes", "2", "--every-steps", "0", "--evaluator-id", "1", "--no-keep-best"},
                                   (dir_ / "follow-old.log").string());
  auto evaluated = [](const fs::path& d) {
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string text = read(d / "evaluations.jsonl");
      if (text.find('\n') != std::string::npos) return nlohmann::json::parse(text.substr(0, text.find('\n')));
      std::this_thread::sleep_for(100ms);
    }
    return nlohmann::json();
  };
  const auto new_result = evaluated(new_dir), old_result = evaluated(old_dir);
  ASSERT_FALSE(new_result.is_null()) << "follow evaluated nothing; its log:\n" << new_form.log();
  ASSERT_FALSE(old_result.is_null()) << "--follow evaluated nothing; its log:\n" << old_form.log();
  EXPECT_EQ(new_result["policy_version"], 1);
  EXPECT_EQ(new_result["evaluator_id"], "0");
  EXPECT_EQ(new_result["seed"], 1) << "live evaluations are on the validation starts";
  EXPECT_EQ(new_result["episodes"], 2);
  EXPECT_EQ(old_result["evaluator_id"], "1");
  for (const char* key : {"policy_version", "survival_rate", "mean_episode_steps", "seed", "episodes"})
    EXPECT_EQ(old_result[key], new_result[key]) << key;
  EXPECT_TRUE(fs::exists(new_dir / "best_policy.pb")) << "a hover evaluator keeps the best policy";
  EXPECT_FALSE(fs::exists(old_dir / "best_policy.pb")) << "--no-keep-best";

  for (auto* child : {&new_form, &old_form}) child->signal(SIGTERM);
  for (auto* child : {&new_form, &old_form}) {
    const auto code = child->wait(20s);
    ASSERT_TRUE(code.has_value()) << child->log();
    EXPECT_EQ(*code, 0) << child->log();
    EXPECT_NE(child->log().find("stopped after 1 evaluations"), std::string::npos) << child->log();
  }
  EXPECT_TRUE(lines_with(new_form.log(), "is now").empty()) << new_form.log();
  const auto notes = lines_with(old_form.log(), "l2f-evaluator: ");
  ASSERT_EQ(notes.size(), 1u) << old_form.log();
  EXPECT_EQ(notes[0], "l2f-evaluator: --follow is now `l2f-evaluator follow --run-dir " + old_dir.string() +
                          " --every-steps 0 --evaluator-id 1 --domain-id " + domain + " --no-keep-best --episodes 2`");
}

}  // namespace
