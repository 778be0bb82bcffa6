// One command-line convention for every program of build/bin and every script under deploy/ and
// bench/: --help prints what it does and exits 0 (starting nothing), --version prints the
// project version and the commit, a usage error (an unknown flag) exits 2 naming the flag, and
// a runtime failure exits 1. Programs and scripts are found by listing, so a new one is checked
// without being named here.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "../support/child_process.hpp"
#include "../support/file_bytes.hpp"

namespace fs = std::filesystem;

namespace {

std::string read_text(const fs::path& path) { return l2f::test::read_bytes(path.string()); }

struct Outcome {
  int status = -1;
  std::string out, err;
};

// Runs `command` (a shell line) with a bound, capturing stdout and stderr apart.
Outcome run(const std::string& command, const std::string& environment = "") {
  static int counter = 0;
  const std::string base = "/tmp/l2f-command-line-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  const std::string line = environment + " timeout 60 " + command + " > '" + base + ".out' 2> '" + base + ".err' < /dev/null";
  const int raw = std::system(line.c_str());
  Outcome o;
  o.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  o.out = read_text(base + ".out");
  o.err = read_text(base + ".err");
  fs::remove(base + ".out");
  fs::remove(base + ".err");
  return o;
}

// Every program in the bin folder but the libFuzzer targets of a sanitizer build (fuzz_*): their
// command line is libFuzzer's (-flag=value; an unknown word is taken for a corpus folder and the
// target fuzzes), and fuzz/run.sh, a script checked below, is how they are run.
std::vector<fs::path> programs() {
  std::vector<fs::path> found;
  for (const auto& entry : fs::directory_iterator(L2F_BIN_DIR))
    if (entry.is_regular_file() && ::access(entry.path().c_str(), X_OK) == 0 &&
        !entry.path().filename().string().starts_with("fuzz_"))
      found.push_back(entry.path());
  std::sort(found.begin(), found.end());
  return found;
}

// Every *.sh under deploy/ (and its subfolders) and bench/, except those sourced by others
// (their header says "sourced, not run").
std::vector<fs::path> scripts() {
  std::vector<fs::path> found;
  for (const char* folder : {"deploy", "bench"}) {
    for (const auto& entry : fs::recursive_directory_iterator(fs::path(L2F_SOURCE_DIR) / folder)) {
      if (!entry.is_regular_file() || entry.path().extension() != ".sh") continue;
      const std::string head = read_text(entry.path()).substr(0, 400);
      if (head.find("sourced, not run") != std::string::npos) continue;
      found.push_back(entry.path());
    }
  }
  std::sort(found.begin(), found.end());
  return found;
}

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }
std::string script_command(const fs::path& p) { return "bash " + quoted(p); }

std::string project_version() {
  std::string v = read_text(fs::path(L2F_SOURCE_DIR) / "VERSION");
  v.erase(v.find_last_not_of(" \n") + 1);
  return v;
}

// The commit of this checkout, as the binaries and scripts print it (empty outside git).
std::string checkout_commit() {
  const Outcome o = run("git -C '" + std::string(L2F_SOURCE_DIR) + "' rev-parse --short=12 HEAD");
  std::string c = o.status == 0 ? o.out : "";
  c.erase(c.find_last_not_of(" \n") + 1);
  return c;
}

void expect_version_line(const std::string& name, const Outcome& o) {
  EXPECT_EQ(o.status, 0) << name << " --version: exit status " << o.status << "\n" << o.err;
  EXPECT_NE(o.out.find(project_version()), std::string::npos)
      << name << " --version does not print the version " << project_version() << ": " << o.out;
  const std::string commit = checkout_commit();
  const std::string expected = "(commit " + (commit.empty() ? std::string("unknown") : commit);
  EXPECT_NE(o.out.find(expected), std::string::npos) << name << " --version: expected '" << expected << "' in " << o.out;
}

TEST(CommandLine, EveryProgramHasHelpVersionAndUsageErrorStatus) {
  const auto found = programs();
  // The processes of every build (benchmarks exist only where L2F_BUILD_BENCH is on).
  for (const char* process : {"l2f-train", "l2f-learner", "l2f-actor", "l2f-evaluator", "l2f-monitor", "l2f-report"})
    ASSERT_TRUE(std::any_of(found.begin(), found.end(), [&](const fs::path& p) { return p.filename() == process; }))
        << process << " missing from " << L2F_BIN_DIR;
  for (const auto& program : found) {
    const std::string name = program.filename().string();
    const Outcome help = run(quoted(program) + " --help");
    EXPECT_EQ(help.status, 0) << name << " --help: exit status " << help.status << "\n" << help.err;
    EXPECT_NE(help.out.find("--help"), std::string::npos) << name << " --help prints no option list: " << help.out;
    EXPECT_NE(help.out.find("--version"), std::string::npos) << name << " --help does not list --version";
    expect_version_line(name, run(quoted(program) + " --version"));
    const Outcome bad = run(quoted(program) + " --no-such-flag");
    EXPECT_EQ(bad.status, 2) << name << " --no-such-flag: exit status " << bad.status << " (usage errors exit 2)";
    EXPECT_NE(bad.err.find("--no-such-flag"), std::string::npos) << name << ": the message names the flag: " << bad.err;
  }
}

TEST(CommandLine, EveryScriptHasHelpVersionAndUsageErrorStatus) {
  const auto found = scripts();
  ASSERT_GE(found.size(), 8u);
  for (const auto& script : found) {
    const std::string name = fs::relative(script, L2F_SOURCE_DIR).string();
    // --help before anything else: setup.sh must not install, train.sh must not train.
    const Outcome help = run(script_command(script) + " --help", "L2F_SKIP_SETUP=1");
    EXPECT_EQ(help.status, 0) << name << " --help: exit status " << help.status << "\n" << help.err;
    EXPECT_GE(help.out.size(), 40u) << name << " --help says too little: " << help.out;
    expect_version_line(name, run(script_command(script) + " --version"));
    const Outcome bad = run(script_command(script) + " --no-such-flag", "L2F_SKIP_SETUP=1");
    EXPECT_EQ(bad.status, 2) << name << " --no-such-flag: exit status " << bad.status << "\n" << bad.err;
    EXPECT_NE(bad.err.find("--no-such-flag"), std::string::npos) << name << ": the message names the flag: " << bad.err;
  }
}

// A runtime failure (a missing file, a DDS configuration that cannot be loaded) exits 1, with a
// message; DDS programs fail at their participant before sending anything.
TEST(CommandLine, RuntimeFailuresExitOne) {
  const std::string bin = L2F_BIN_DIR, src = L2F_SOURCE_DIR;
  const std::string bad_dds = "CYCLONEDDS_URI=file:///l2f-no-such-config.xml";
  // A config file that exists but is not a valid run config: its content is a runtime failure
  // (a missing file is a usage error, caught by the flag's check).
  const std::string scratch = l2f::test::scratch_directory("l2f-command-line");
  const std::string bad_config = scratch + "/bad.textproto";
  std::ofstream(bad_config) << "no_such_field: 1\n";
  const std::vector<std::pair<std::string, std::string>> cases{
      {"", bin + "/l2f-train --config " + bad_config + " --out " + scratch + "/train"},
      {"", bin + "/l2f-learner --config " + bad_config + " --run-dir " + scratch + "/learner"},
      {bad_dds, bin + "/l2f-actor --actor-id 0 --domain-id 150"},
      {bad_dds, bin + "/l2f-monitor --once --domain-id 150"},
      {"", bin + "/l2f-evaluator hover --policy /l2f-no-such-file"},
      {"", bin + "/l2f-export --policy /l2f-no-such-file --out " + scratch + "/export.h"},
      {"", bin + "/l2f-recoverability --airframe /l2f-no-such-file"},
      {"", bin + "/l2f-recoverability --config " + bad_config},
      {"", bin + "/l2f-report figure2 --constant-reward /l2f-no-such-file --error-integral /l2f-no-such-file "
           "--out " + scratch + "/report"},
      {"L2F_SKIP_SETUP=1", "bash " + src + "/deploy/train.sh --config /l2f-no-such-file"},
      {"L2F_SKIP_SETUP=1", "bash " + src + "/deploy/train.sh --resume /l2f-no-such-dir"},
      {"L2F_BIN=/l2f-no-such-dir", "bash " + src + "/bench/service_bar.sh"},
  };
  for (const auto& [environment, command] : cases) {
    const Outcome o = run(command, environment);
    EXPECT_EQ(o.status, 1) << command << ": exit status " << o.status << "\n" << o.out << o.err;
    EXPECT_FALSE(o.err.empty()) << command << ": a failure says what failed";
  }
}

}  // namespace
