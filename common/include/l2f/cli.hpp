// The command line of every l2f program (CLI11): --help and --version everywhere, and one
// exit-status convention shared with the deploy scripts (deploy/common.sh): 0 success, 2 a usage
// error (CLI11's own parse errors included), 1 a runtime failure.
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>

namespace l2f::cli {

inline constexpr int kSuccess = 0;
inline constexpr int kRuntimeFailure = 1;
inline constexpr int kUsageError = 2;

// "<program> <version> (commit <hash>)", program being the basename of argv0.
std::string version_line(const std::string& argv0);

// Adds --version, then parses. Returns nothing when the program should go on, else the status to
// exit with: 0 after --help or --version (printed to stdout), 2 after a usage error (CLI11's
// message and a pointer to --help printed to stderr).
std::optional<int> parse(CLI::App& app, int argc, char** argv);

}  // namespace l2f::cli

// In main: parses, and returns from main when the command line asks to exit.
#define L2F_CLI_PARSE(app, argc, argv)                                        \
  do {                                                                        \
    if (const auto l2f_exit_status_ = ::l2f::cli::parse((app), (argc), (argv))) \
      return *l2f_exit_status_;                                               \
  } while (false)
