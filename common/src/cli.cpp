// Command lines of every l2f program (l2f/cli.hpp).
#include "l2f/cli.hpp"

#include <cctype>
#include <filesystem>
#include <iostream>

#include "l2f/version.hpp"

namespace l2f::cli {

std::string version_line(const std::string& argv0) {
  return std::filesystem::path(argv0).filename().string() + " " + project_version() + " (commit " + build_commit() +
         ")";
}

namespace {

// An option name no part of the command line knows (CLI11 would report a missing required
// option first, hiding the misspelled one that caused it). Values that look like negative
// numbers are not option names.
std::optional<std::string> unknown_option(CLI::App& app, int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") break;
    if (arg.size() < 2 || arg[0] != '-' || std::isdigit(static_cast<unsigned char>(arg[1])) || arg[1] == '.') continue;
    const std::string name = arg.substr(0, arg.find('='));
    // A bundle of short flags ("-ab") or a short option with its value ("-n5") is CLI11's to judge.
    if (name[1] != '-' && name.size() > 2) continue;
    bool known = app.get_option_no_throw(name) != nullptr;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
      known = known || sub->get_option_no_throw(name) != nullptr;
    if (!known) return name;
  }
  return std::nullopt;
}

}  // namespace

std::optional<int> parse(CLI::App& app, int argc, char** argv) {
  const std::string line = version_line(argc > 0 ? argv[0] : "l2f");
  const std::string program = line.substr(0, line.find(' '));
  app.set_version_flag("--version", [line] { return line; }, "print the version and the commit, and exit");
  if (const auto name = unknown_option(app, argc, argv)) {
    std::cerr << program << ": unknown option " << *name << "\nRun with --help for the options.\n";
    return kUsageError;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return kSuccess;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    return kSuccess;
  } catch (const CLI::CallForVersion&) {
    std::cout << line << "\n";
    return kSuccess;
  } catch (const CLI::ParseError& e) {
    std::cerr << program << ": " << e.what() << "\nRun with --help for the options.\n";
    return kUsageError;
  }
  return std::nullopt;
}

}  // namespace l2f::cli
