// l2f-evaluator: the benchmarks of one saved policy (hover, tracking), the live evaluator of a
// run (follow) and a run's final evaluation (finish-run). The command line and what each
// subcommand does live in the evaluator library (l2f/evaluator/command_line.hpp, commands.hpp).
#include <CLI/CLI.hpp>

#include <iostream>
#include <variant>

#include "l2f/cli.hpp"
#include "l2f/evaluator/command_line.hpp"
#include "l2f/evaluator/commands.hpp"

namespace {

template <typename... F>
struct Overloaded : F... {
  using F::operator()...;
};
// clang 14 (the sanitizer builds) does not deduce aggregate template arguments (P1816) by itself.
template <typename... F>
Overloaded(F...) -> Overloaded<F...>;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-evaluator: hover and figure-eight tracking benchmarks of a policy snapshot, the live evaluator "
               "of a run and its final evaluation"};
  l2f::evaluator::CommandLine command_line(app);
  L2F_CLI_PARSE(app, argc, argv);
  if (const auto note = command_line.old_form_note(); !note.empty()) std::cerr << note << "\n";
  namespace e = l2f::evaluator;
  return std::visit(Overloaded{[](const e::HoverCommand& c) { return e::run_hover(c); },
                               [](const e::TrackingCommand& c) { return e::run_tracking(c); },
                               [](const e::FollowCommand& c) { return e::run_follow(c); },
                               [](const e::FinishRunCommand& c) { return e::run_finish_run(c); }},
                    command_line.command());
}
