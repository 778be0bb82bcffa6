// l2f-evaluator's command line (CLI11): one subcommand per program of commands.hpp,
//   l2f-evaluator hover      --policy F | --controller geometric  [benchmark options]
//   l2f-evaluator tracking   --policy F | --controller geometric  [benchmark options]
//   l2f-evaluator follow     --run-dir D  [live options]
//   l2f-evaluator finish-run D  [--final-policy-only] [seeds, episodes]
// each with its own options and --help. The flag forms of earlier versions (--benchmark
// hover|tracking, a bare --policy or --controller meaning hover, --follow, --finish-run DIR)
// keep working with their old options and checks, hidden from --help, for the command lines
// written for earlier versions (scripts, notes of finished experiments). They map onto the same
// commands, and the program says which subcommand line means the same (old_form_note).
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "l2f/evaluator/commands.hpp"

namespace l2f::evaluator {

class CommandLine {
 public:
  // Adds the subcommands and the old flags to `app`, the program's top-level CLI::App; the
  // options are bound to this object, which must outlive the parse. A command line with neither
  // a subcommand nor an old flag, or with old flags before a subcommand, fails the parse
  // (CLI::ParseError, a usage error).
  explicit CommandLine(CLI::App& app);
  CommandLine(const CommandLine&) = delete;
  CommandLine& operator=(const CommandLine&) = delete;

  // After a successful parse: what to run.
  Command command() const;
  // After a successful parse: empty for a subcommand; for an old flag form the line to print
  // on stderr, e.g. "l2f-evaluator: --finish-run DIR is now `l2f-evaluator finish-run runs/r1`".
  std::string old_form_note() const;

 private:
  // The variables of the old flags, as the single-command-line evaluator had them.
  struct OldFlags {
    std::string policy_path, controller, benchmark = "hover", config_path, airframe_path, out_path;
    std::string log_level = "info";
    int episodes = HoverCommand{}.episodes;
    std::uint64_t seed = 0, validation_seed = kValidationSeed;
    double interval_s = TrackingCommand{}.interval_s;
    int cycles = TrackingCommand{}.cycles;
    bool no_trajectories = false, reference_rules = false;
    bool follow = false, no_keep_best = false;
    std::string run_directory, evaluator_id = FollowCommand{}.evaluator_id;
    std::uint64_t every_steps = FollowCommand{}.every_steps;
    unsigned domain_id = 0;
    std::string finish_run_directory;
    bool final_policy_only = false;
  };
  void add_old_flags(CLI::App& app);
  Command old_form_command() const;
  // The first old flag given, or nullptr.
  const CLI::Option* first_old_flag() const;

  HoverCommand hover_;
  TrackingCommand tracking_;
  FollowCommand follow_;
  std::string follow_benchmark_ = "hover";
  FinishRunCommand finish_run_;
  OldFlags old_;
  std::vector<CLI::Option*> old_flags_;
  CLI::Option* old_benchmark_ = nullptr;
  CLI::App *hover_app_ = nullptr, *tracking_app_ = nullptr, *follow_app_ = nullptr, *finish_run_app_ = nullptr;
};

// The subcommand line (without the program name) that means `command`: options at their
// defaults left out, arguments shell-quoted where needed, e.g.
// "hover --policy runs/r1/policy.pb --episodes 5".
std::string subcommand_line(const Command& command);

}  // namespace l2f::evaluator
