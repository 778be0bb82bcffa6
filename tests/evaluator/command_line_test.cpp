// l2f-evaluator's command line in process (l2f/evaluator/command_line.hpp): every old flag form
// means exactly the command of its subcommand form, the line it names parses back to the same
// command, and what is no command (nothing, old flags before a subcommand, a benchmark of
// nothing) fails the parse.
#include "l2f/evaluator/command_line.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

namespace l2f::evaluator {
namespace {

struct Parsed {
  Command command;
  std::string note;
};

// Parses `args` (without the program name) as l2f-evaluator would; nullopt on a parse error.
std::optional<Parsed> parse(std::vector<std::string> args) {
  CLI::App app{"l2f-evaluator"};
  CommandLine command_line(app);
  std::reverse(args.begin(), args.end());  // CLI11 takes the vector last argument first
  try {
    app.parse(args);
  } catch (const CLI::ParseError&) {
    return std::nullopt;
  }
  return Parsed{command_line.command(), command_line.old_form_note()};
}

std::optional<Parsed> parse_line(const std::string& line) {
  CLI::App app{"l2f-evaluator"};
  CommandLine command_line(app);
  try {
    app.parse(line, false);
  } catch (const CLI::ParseError&) {
    return std::nullopt;
  }
  return Parsed{command_line.command(), command_line.old_form_note()};
}

TEST(EvaluatorCommandLine, EveryOldFormMeansItsSubcommandForm) {
  const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> pairs{
      {{"--policy", "p.pb"}, {"hover", "--policy", "p.pb"}},
      {{"--controller", "geometric", "--episodes", "7", "--seed", "3", "--no-trajectories", "--reference-rules"},
       {"hover", "--controller", "geometric", "--episodes", "7", "--seed", "3", "--no-trajectories",
        "--reference-rules"}},
      {{"--benchmark", "hover", "--policy", "p.pb", "--config", "c.textproto", "--airframe", "a.textproto", "--out",
        "o.json", "--log-level", "warn"},
       {"hover", "--policy", "p.pb", "--config", "c.textproto", "--airframe", "a.textproto", "--out", "o.json",
        "--log-level", "warn"}},
      {{"--benchmark", "tracking", "--controller", "geometric", "--interval-s", "15", "--cycles", "1", "--seed", "4"},
       {"tracking", "--controller", "geometric", "--interval-s", "15", "--cycles", "1", "--seed", "4"}},
      {{"--follow", "--run-dir", "runs/r1", "--evaluator-id", "1", "--benchmark", "tracking", "--interval-s", "15",
        "--every-steps", "4000", "--domain-id", "42", "--validation-seed", "5", "--no-keep-best"},
       {"follow", "--run-dir", "runs/r1", "--evaluator-id", "1", "--benchmark", "tracking", "--interval-s", "15",
        "--every-steps", "4000", "--domain-id", "42", "--validation-seed", "5", "--no-keep-best"}},
      {{"--follow", "--run-dir", "runs/r1", "--episodes", "4"}, {"follow", "--run-dir", "runs/r1", "--episodes", "4"}},
      {{"--finish-run", "runs/r1", "--final-policy-only", "--seed", "2", "--validation-seed", "3", "--episodes", "9"},
       {"finish-run", "runs/r1", "--final-policy-only", "--seed", "2", "--validation-seed", "3", "--episodes", "9"}},
  };
  for (const auto& [old_form, new_form] : pairs) {
    const std::string name = ::testing::PrintToString(old_form);
    const auto old_parsed = parse(old_form), new_parsed = parse(new_form);
    ASSERT_TRUE(old_parsed) << name;
    ASSERT_TRUE(new_parsed) << ::testing::PrintToString(new_form);
    EXPECT_EQ(old_parsed->command, new_parsed->command)
        << name << " means `" << subcommand_line(old_parsed->command) << "`, not `"
        << subcommand_line(new_parsed->command) << "`";
    EXPECT_EQ(new_parsed->note, "") << "a subcommand is no old form";
    EXPECT_NE(old_parsed->note.find("is now `l2f-evaluator " + subcommand_line(new_parsed->command) + "`"),
              std::string::npos)
        << name << ": " << old_parsed->note;
  }
  EXPECT_NE(parse({"--finish-run", "runs/r1"})->note.find("--finish-run DIR is now `l2f-evaluator finish-run runs/r1`"),
            std::string::npos);
  EXPECT_NE(parse({"--policy", "p.pb"})->note.find("--policy FILE without a subcommand"), std::string::npos);
}

// The named line is the command: options at their defaults left out, every other one given,
// a path with a space quoted.
TEST(EvaluatorCommandLine, TheNamedSubcommandLineParsesBackToTheSameCommand) {
  HoverCommand hover;
  hover.policy_path = "/tmp/my runs/policy.pb";
  hover.config_path = "c.textproto";
  hover.episodes = 3;
  hover.seed = 9;
  hover.record_trajectories = false;
  hover.out_path = "out.json";
  TrackingCommand tracking;
  tracking.controller = "geometric";
  tracking.interval_s = 15;
  tracking.cycles = 0;
  tracking.log_level = "error";
  FollowCommand follow;
  follow.run_directory = "runs/r1";
  follow.benchmark = Benchmark::kTracking;
  follow.every_steps = 0;
  follow.evaluator_id = "tracker";
  follow.keep_best = false;
  follow.domain_id = 7;
  follow.interval_s = 5.25;
  FinishRunCommand finish;
  finish.run_directory = "runs/r 2";
  finish.select_best = false;
  finish.test_seed = 5;
  finish.validation_seed = 0;
  for (const Command& command : std::vector<Command>{hover, tracking, follow, finish, HoverCommand{}}) {
    const std::string line = subcommand_line(command);
    const auto parsed = parse_line(line);
    if (std::holds_alternative<HoverCommand>(command) && std::get<HoverCommand>(command).policy_path.empty()) {
      EXPECT_FALSE(parsed) << "hover of nothing parsed: " << line;
      continue;
    }
    ASSERT_TRUE(parsed) << line;
    EXPECT_EQ(parsed->command, command) << line << " parses to " << subcommand_line(parsed->command);
  }
  EXPECT_EQ(subcommand_line(FinishRunCommand{"runs/r1"}), "finish-run runs/r1");
}

TEST(EvaluatorCommandLine, WhatIsNoCommandFailsTheParse) {
  EXPECT_FALSE(parse({})) << "no subcommand";
  EXPECT_FALSE(parse({"--episodes", "5", "hover", "--controller", "geometric"})) << "an old flag before a subcommand";
  EXPECT_FALSE(parse({"hover"})) << "a benchmark of nothing";
  EXPECT_FALSE(parse({"hover", "--policy", "p.pb", "--controller", "geometric"}));
  EXPECT_FALSE(parse({"hover", "--controller", "geometric", "tracking"})) << "two subcommands";
  EXPECT_FALSE(parse({"hover", "--policy", "p.pb", "--interval-s", "15"})) << "another subcommand's option";
  EXPECT_FALSE(parse({"follow"})) << "follow without --run-dir";
  EXPECT_FALSE(parse({"finish-run"})) << "finish-run without its directory";
  EXPECT_FALSE(parse({"hover", "--policy", "p.pb", "--log-level", "loud"}));
  // The old forms keep their own checks.
  EXPECT_FALSE(parse({"--run-dir", "runs/r1"})) << "--run-dir needs --follow";
  EXPECT_FALSE(parse({"--final-policy-only"})) << "--final-policy-only needs --finish-run";
  EXPECT_FALSE(parse({"--benchmark", "circle", "--controller", "geometric"}));
  EXPECT_FALSE(parse({"--follow", "--policy", "p.pb"}));
  EXPECT_TRUE(parse({"hover", "--controller", "geometric"}));
}

}  // namespace
}  // namespace l2f::evaluator
