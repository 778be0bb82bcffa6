// l2f-evaluator's command line (l2f/evaluator/command_line.hpp).
#include "l2f/evaluator/command_line.hpp"

#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <memory>
#include <string_view>
#include <type_traits>
#include <variant>

namespace l2f::evaluator {

namespace {

// The help group of the old flags, which the top-level --help leaves out (the footer names them).
constexpr const char* kOldFlags = "Old flag forms";

class HelpWithoutOldFlags : public CLI::Formatter {
 public:
  std::string make_group(std::string group, bool is_positional, std::vector<const CLI::Option*> opts) const override {
    if (group == kOldFlags) return "";
    return CLI::Formatter::make_group(std::move(group), is_positional, std::move(opts));
  }
};

// spdlog's level names (l2f::setup_logging), checked while parsing: a misspelt level is a usage
// error, not a failure after the work started.
CLI::Validator log_level_check() {
  return CLI::Validator(
      [](std::string& level) -> std::string {
        if (spdlog::level::from_str(level) == spdlog::level::off && level != "off")
          return "unknown log level '" + level + "' (trace, debug, info, warn, error, critical, off)";
        return "";
      },
      "");
}

CLI::Option* add_log_level(CLI::App& app, std::string& level) {
  return app.add_option("--log-level", level, "trace, debug, info, warn, error, off")
      ->check(log_level_check())
      ->capture_default_str();
}

CLI::Option* add_episodes(CLI::App& app, int& episodes, const std::string& what) {
  return app.add_option("--episodes", episodes, what)->check(CLI::Range(1, 10000))->capture_default_str();
}

CLI::Option* add_validation_seed(CLI::App& app, std::uint64_t& seed, const std::string& what) {
  return app.add_option("--validation-seed", seed, what)->capture_default_str();
}

// `prefix`: what the options apply to, where the subcommand has more than one benchmark.
void add_tracking_options(CLI::App& app, double& interval_s, int& cycles, const std::string& prefix = "") {
  app.add_option("--interval-s", interval_s, prefix + "Seconds per figure-eight cycle (5.5 normal, 15 slow)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--cycles", cycles, prefix + "Figure-eight cycles after the 2 s ramp")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
}

// What a one-policy benchmark flies and on which environment; one of --policy and --controller
// is required.
void add_flown_options(CLI::App& app, FlownCommand& command) {
  auto* policy = app.add_option("--policy", command.policy_path, "Policy snapshot (policy.pb) to evaluate");
  app.add_option("--controller", command.controller, "Evaluate a built-in controller instead of a snapshot")
      ->check(CLI::IsMember({"geometric"}))
      ->excludes(policy);
  app.add_option("--config", command.config_path,
                 "Run config (text proto) the policy was trained with; default: the paper's");
  app.add_option("--airframe", command.airframe_path,
                 "Fly on this airframe instead of the config's (a DynamicsConfig text proto, e.g. "
                 "deploy/airframes/crazyflie-heavy.textproto); the rest of the environment stays the config's");
  app.callback([&command] {
    if (command.policy_path.empty() && command.controller.empty())
      throw CLI::RequiredError("--policy FILE or --controller NAME");
  });
}

void add_output_options(CLI::App& app, FlownCommand& command) {
  app.add_option("--seed", command.seed, "Fixed evaluation seed of the starts (independent of training)")
      ->capture_default_str();
  app.add_option("--out", command.out_path, "Write the result JSON here (default: stdout)");
  add_log_level(app, command.log_level);
}

// Shell words: a path with a space or a quote stays one word when the line is pasted.
std::string word(const std::string& text) {
  constexpr std::string_view kPlain = "_./:=@%+,-";
  const bool plain = !text.empty() && std::all_of(text.begin(), text.end(), [&](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || kPlain.find(c) != std::string_view::npos;
  });
  if (plain) return text;
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

template <typename T>
void option(std::string& line, const char* name, const T& value, const T& default_value) {
  if (value == default_value) return;
  line += std::string(" ") + name + " ";
  if constexpr (std::is_same_v<T, std::string>)
    line += word(value);
  else
    line += fmt::format("{}", value);
}

void flag(std::string& line, const char* name, bool given) {
  if (given) line += std::string(" ") + name;
}

std::string flown_line(const char* subcommand, const FlownCommand& c) {
  const FlownCommand d;
  std::string line = subcommand;
  option(line, "--policy", c.policy_path, d.policy_path);
  option(line, "--controller", c.controller, d.controller);
  option(line, "--config", c.config_path, d.config_path);
  option(line, "--airframe", c.airframe_path, d.airframe_path);
  return line;
}

void output_line(std::string& line, const FlownCommand& c) {
  const FlownCommand d;
  option(line, "--seed", c.seed, d.seed);
  option(line, "--out", c.out_path, d.out_path);
  option(line, "--log-level", c.log_level, d.log_level);
}

}  // namespace

CommandLine::CommandLine(CLI::App& app) {
  app.formatter(std::make_shared<HelpWithoutOldFlags>());
  app.require_subcommand(0, 1);

  hover_app_ = app.add_subcommand(
      "hover", "Hover rollouts of a policy snapshot or a built-in controller by the evaluation protocol of FACTS "
               "section 9; the result JSON goes to --out or stdout");
  add_flown_options(*hover_app_, hover_);
  add_episodes(*hover_app_, hover_.episodes, "Episodes");
  hover_app_->add_flag("--reference-rules", hover_.reference_rules,
                       "Fly as the reference's own evaluation program did (no observation noise, no disturbances; "
                       "common/include/l2f/evaluation.hpp), for comparing with its figures");
  hover_app_->add_flag_callback(
      "--no-trajectories", [this] { hover_.record_trajectories = false; },
      "Leave the per-episode positions out of the JSON");
  add_output_options(*hover_app_, hover_);

  tracking_app_ = app.add_subcommand(
      "tracking", "Figure-eight tracking (FACTS section 5) of a policy snapshot or a built-in controller; the result "
                  "JSON goes to --out or stdout");
  add_flown_options(*tracking_app_, tracking_);
  add_tracking_options(*tracking_app_, tracking_.interval_s, tracking_.cycles);
  add_output_options(*tracking_app_, tracking_);

  follow_app_ = app.add_subcommand(
      "follow", "Evaluate a run's new policy versions live from the policy topic (DDS); the environment comes from the "
                "learner's run configuration, results go to RUN_DIR/evaluations.jsonl and the metrics topic");
  follow_app_->add_option("--run-dir", follow_.run_directory, "Results are appended to RUN_DIR/evaluations.jsonl")
      ->required();
  follow_app_->add_option("--benchmark", follow_benchmark_, "hover (FACTS 9 rollouts) or tracking (figure eight)")
      ->check(CLI::IsMember({"hover", "tracking"}))
      ->capture_default_str();
  follow_app_->add_option("--every-steps", follow_.every_steps, "At most one evaluation per this many training steps")
      ->capture_default_str();
  follow_app_->add_option("--evaluator-id", follow_.evaluator_id,
                          "This evaluator's id on the status and metrics topics (one per live benchmark)")
      ->capture_default_str();
  follow_app_->add_option("--domain-id", follow_.domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  follow_app_->add_flag_callback(
      "--no-keep-best", [this] { follow_.keep_best = false; }, "Do not keep RUN_DIR/best_policy.pb (hover)");
  add_validation_seed(*follow_app_, follow_.validation_seed,
                      "Seed of the validation starts every version is evaluated on and that choose best_policy.pb");
  add_episodes(*follow_app_, follow_.episodes, "Hover: episodes");
  add_tracking_options(*follow_app_, follow_.interval_s, follow_.cycles, "Tracking: ");
  add_log_level(*follow_app_, follow_.log_level);

  finish_run_app_ = app.add_subcommand(
      "finish-run", "The run's last step: validate the final policy RUN_DIR/policy.pb, deliver the best validated "
                    "policy (best_policy.pb) and write its test evaluation to RUN_DIR/eval.json and the final "
                    "policy's to RUN_DIR/eval-final-policy.json");
  finish_run_app_->add_option("RUN_DIR", finish_run_.run_directory, "The run directory")->required();
  finish_run_app_->add_flag_callback(
      "--final-policy-only", [this] { finish_run_.select_best = false; },
      "Deliver policy.pb whatever the validation says");
  finish_run_app_->add_option("--seed", finish_run_.test_seed, "Seed of the test starts (FACTS section 9)")
      ->capture_default_str();
  add_validation_seed(*finish_run_app_, finish_run_.validation_seed,
                      "Seed of the validation starts that choose the delivered policy (must differ from --seed)");
  add_episodes(*finish_run_app_, finish_run_.episodes, "Episodes of each validation and test");
  add_log_level(*finish_run_app_, finish_run_.log_level);

  // After the subcommands, which would inherit it.
  app.footer(
      "Run l2f-evaluator SUBCOMMAND --help for the options of each. The flag forms of earlier versions "
      "(--benchmark hover|tracking, --policy or --controller alone, --follow, --finish-run DIR) still work and name "
      "their subcommand line on stderr.");
  add_old_flags(app);
  app.final_callback([this, &app] {
    const CLI::Option* old = first_old_flag();
    const auto subcommands = app.get_subcommands();
    if (subcommands.empty() && old == nullptr)
      throw CLI::RequiredError("a subcommand (hover, tracking, follow or finish-run)");
    if (!subcommands.empty() && old != nullptr)
      throw CLI::ValidationError(old->get_name() + " comes before the subcommand " + subcommands.front()->get_name() +
                                 ": give the subcommand first, then its options");
  });
}

// The old command line, option for option (its checks, needs and excludes included), so that
// every line that worked still means what it meant.
void CommandLine::add_old_flags(CLI::App& app) {
  auto old = [this](CLI::Option* option) {
    option->group(kOldFlags);
    old_flags_.push_back(option);
    return option;
  };
  auto* policy = old(app.add_option("--policy", old_.policy_path, "Policy snapshot (policy.pb) to evaluate"));
  old(app.add_option("--controller", old_.controller, "Evaluate a built-in controller instead of a snapshot"))
      ->check(CLI::IsMember({"geometric"}))
      ->excludes(policy);
  old_benchmark_ = old(app.add_option("--benchmark", old_.benchmark, "hover or tracking"))
                       ->check(CLI::IsMember({"hover", "tracking"}));
  old(add_episodes(app, old_.episodes, "Hover: episodes"));
  old(app.add_option("--seed", old_.seed, "Evaluation seed of the test starts"));
  old(add_validation_seed(app, old_.validation_seed, "Seed of the validation starts"));
  old(app.add_option("--interval-s", old_.interval_s, "Tracking: seconds per cycle"))->check(CLI::PositiveNumber);
  old(app.add_option("--cycles", old_.cycles, "Tracking: cycles after the 2 s ramp"))->check(CLI::Range(0, 1000));
  old(app.add_option("--config", old_.config_path, "Run config the policy was trained with"));
  old(app.add_option("--airframe", old_.airframe_path, "Fly on this airframe instead of the config's"));
  old(app.add_flag("--reference-rules", old_.reference_rules, "Hover: fly by the reference's rules"));
  old(app.add_option("--out", old_.out_path, "Write the result JSON here"));
  old(app.add_flag("--no-trajectories", old_.no_trajectories, "Hover: no per-episode positions"));
  old(add_log_level(app, old_.log_level));
  auto* follow = old(app.add_flag("--follow", old_.follow, "Evaluate new policy versions live"));
  follow->excludes(policy);
  old(app.add_option("--run-dir", old_.run_directory, "Follow: the run directory"))->needs(follow);
  old(app.add_option("--every-steps", old_.every_steps, "Follow: training steps between evaluations"));
  old(app.add_option("--evaluator-id", old_.evaluator_id, "Follow: this evaluator's id"))->needs(follow);
  old(app.add_option("--domain-id", old_.domain_id, "Follow: DDS domain id"))->check(CLI::Range(0u, 232u));
  old(app.add_flag("--no-keep-best", old_.no_keep_best, "Follow: do not keep best_policy.pb"))->needs(follow);
  auto* finish = old(app.add_option("--finish-run", old_.finish_run_directory, "Finish the run RUN_DIR"))
                     ->excludes(policy)
                     ->excludes(follow);
  old(app.add_flag("--final-policy-only", old_.final_policy_only, "Finish: deliver policy.pb"))->needs(finish);
}

const CLI::Option* CommandLine::first_old_flag() const {
  for (const CLI::Option* option : old_flags_)
    if (option->count() > 0) return option;
  return nullptr;
}

Command CommandLine::old_form_command() const {
  if (!old_.finish_run_directory.empty()) {
    FinishRunCommand c;
    c.run_directory = old_.finish_run_directory;
    c.select_best = !old_.final_policy_only;
    c.validation_seed = old_.validation_seed;
    c.test_seed = old_.seed;
    c.episodes = old_.episodes;
    c.log_level = old_.log_level;
    return c;
  }
  if (old_.follow) {
    FollowCommand c;
    c.run_directory = old_.run_directory;
    c.evaluator_id = old_.evaluator_id;
    c.every_steps = old_.every_steps;
    c.benchmark = benchmark_from_name(old_.benchmark);
    c.episodes = old_.episodes;
    c.interval_s = old_.interval_s;
    c.cycles = old_.cycles;
    c.validation_seed = old_.validation_seed;
    c.keep_best = !old_.no_keep_best;
    c.domain_id = old_.domain_id;
    c.log_level = old_.log_level;
    return c;
  }
  FlownCommand flown;
  flown.policy_path = old_.policy_path;
  flown.controller = old_.controller;
  flown.config_path = old_.config_path;
  flown.airframe_path = old_.airframe_path;
  flown.seed = old_.seed;
  flown.out_path = old_.out_path;
  flown.log_level = old_.log_level;
  if (benchmark_from_name(old_.benchmark) == Benchmark::kTracking) {
    TrackingCommand c;
    static_cast<FlownCommand&>(c) = flown;
    c.interval_s = old_.interval_s;
    c.cycles = old_.cycles;
    return c;
  }
  HoverCommand c;
  static_cast<FlownCommand&>(c) = flown;
  c.episodes = old_.episodes;
  c.reference_rules = old_.reference_rules;
  c.record_trajectories = !old_.no_trajectories;
  return c;
}

Command CommandLine::command() const {
  if (hover_app_->parsed()) return hover_;
  if (tracking_app_->parsed()) return tracking_;
  if (follow_app_->parsed()) {
    FollowCommand c = follow_;
    c.benchmark = benchmark_from_name(follow_benchmark_);
    return c;
  }
  if (finish_run_app_->parsed()) return finish_run_;
  return old_form_command();
}

std::string CommandLine::old_form_note() const {
  if (first_old_flag() == nullptr) return "";
  std::string form;
  if (!old_.finish_run_directory.empty())
    form = "--finish-run DIR";
  else if (old_.follow)
    form = "--follow";
  else if (old_benchmark_->count() > 0)
    form = "--benchmark " + old_.benchmark;
  else if (!old_.policy_path.empty())
    form = "--policy FILE without a subcommand";
  else if (!old_.controller.empty())
    form = "--controller NAME without a subcommand";
  else
    form = "a benchmark without a subcommand";
  return "l2f-evaluator: " + form + " is now `l2f-evaluator " + subcommand_line(command()) + "`";
}

std::string subcommand_line(const Command& command) {
  struct Line {
    std::string operator()(const HoverCommand& c) const {
      const HoverCommand d;
      std::string line = flown_line("hover", c);
      option(line, "--episodes", c.episodes, d.episodes);
      flag(line, "--reference-rules", c.reference_rules);
      flag(line, "--no-trajectories", !c.record_trajectories);
      output_line(line, c);
      return line;
    }
    std::string operator()(const TrackingCommand& c) const {
      const TrackingCommand d;
      std::string line = flown_line("tracking", c);
      option(line, "--interval-s", c.interval_s, d.interval_s);
      option(line, "--cycles", c.cycles, d.cycles);
      output_line(line, c);
      return line;
    }
    std::string operator()(const FollowCommand& c) const {
      const FollowCommand d;
      std::string line = "follow --run-dir " + word(c.run_directory);
      if (c.benchmark != d.benchmark) line += std::string(" --benchmark ") + benchmark_name(c.benchmark);
      option(line, "--every-steps", c.every_steps, d.every_steps);
      option(line, "--evaluator-id", c.evaluator_id, d.evaluator_id);
      option(line, "--domain-id", c.domain_id, d.domain_id);
      flag(line, "--no-keep-best", !c.keep_best);
      option(line, "--validation-seed", c.validation_seed, d.validation_seed);
      option(line, "--episodes", c.episodes, d.episodes);
      option(line, "--interval-s", c.interval_s, d.interval_s);
      option(line, "--cycles", c.cycles, d.cycles);
      option(line, "--log-level", c.log_level, d.log_level);
      return line;
    }
    std::string operator()(const FinishRunCommand& c) const {
      const FinishRunCommand d;
      std::string line = "finish-run " + word(c.run_directory);
      flag(line, "--final-policy-only", !c.select_best);
      option(line, "--seed", c.test_seed, d.test_seed);
      option(line, "--validation-seed", c.validation_seed, d.validation_seed);
      option(line, "--episodes", c.episodes, d.episodes);
      option(line, "--log-level", c.log_level, d.log_level);
      return line;
    }
  };
  return std::visit(Line{}, command);
}

}  // namespace l2f::evaluator
