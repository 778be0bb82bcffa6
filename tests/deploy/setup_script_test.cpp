// deploy/setup.sh, the install path of every first run, on machines with none, some or all of
// the project's Debian packages, without needing such a machine: stand-ins for dpkg-query,
// apt-get and cmake come first on PATH and record how they were called. dpkg-query answers as the
// real one does (status lines for installed packages, exit status 1 when any is unknown);
// apt-get can fail as it does without a network. Each case runs on to the configure step.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../support/child_process.hpp"
#include "../support/file_bytes.hpp"

namespace fs = std::filesystem;

namespace {

std::string read_text(const fs::path& path) { return l2f::test::read_bytes(path.string()); }

void write_executable(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
  fs::permissions(path, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
}

std::vector<std::string> words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// The package names of deploy/debian-packages.txt (first word of each line, # comments).
std::vector<std::string> project_packages() {
  std::ifstream in(std::string(L2F_SOURCE_DIR) + "/deploy/debian-packages.txt");
  std::vector<std::string> names;
  for (std::string line; std::getline(in, line);) {
    line = line.substr(0, line.find('#'));
    const auto w = words(line);
    if (!w.empty()) names.push_back(w[0]);
  }
  return names;
}

struct SetupRun {
  int status = -1;
  std::string output;            // stdout and stderr
  std::string apt_calls;         // one line per apt-get call (its arguments)
  std::string cmake_calls;       // one line per cmake call
};

class SetupScript : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = l2f::test::scratch_directory("l2f-setup-script");
    // A copy of what setup.sh reads, so that nothing touches this checkout's build folder.
    fs::create_directories(dir_ / "repo/deploy");
    for (const char* f : {"deploy/setup.sh", "deploy/common.sh", "deploy/debian-packages.txt", "VERSION"})
      fs::copy_file(fs::path(L2F_SOURCE_DIR) / f, dir_ / "repo" / f);
    const fs::path bin = dir_ / "bin";
    fs::create_directories(bin);
    // dpkg-query -W -f=FORMAT NAME...: a status line for each installed name, an error line and
    // exit status 1 for the others, as Debian's does.
    write_executable(bin / "dpkg-query", "#!/bin/bash\nstatus=0\nfor a in \"$@\"; do\n  [[ $a == -* ]] && continue\n"
                                         "  if grep -qx \"$a\" \"" + (dir_ / "installed").string() + "\"; then\n"
                                         "    echo \"$a install ok installed\"\n  else\n"
                                         "    echo \"dpkg-query: no packages found matching $a\" >&2; status=1\n"
                                         "  fi\ndone\nexit $status\n");
    // apt-get: records its arguments; with a file "apt-fails" it answers as without a network.
    write_executable(bin / "apt-get",
                     "#!/bin/bash\necho \"$*\" >> \"" + (dir_ / "apt-calls").string() + "\"\n"
                     "if [[ -f \"" + (dir_ / "apt-fails").string() + "\" ]]; then\n"
                     "  echo \"Err:1 http://deb.debian.org/debian bookworm InRelease\"\n"
                     "  echo \"  Temporary failure resolving 'deb.debian.org'\"\n"
                     "  echo \"W: Some index files failed to download. They have been ignored.\"\n"
                     "  [[ $1 == install ]] && { echo \"E: Unable to locate package ${@: -1}\"; exit 100; }\n"
                     "fi\nexit 0\n");
    // cmake: records its arguments, makes the -B folder, and builds one fake target.
    write_executable(bin / "cmake",
                     "#!/bin/bash\necho \"$*\" >> \"" + (dir_ / "cmake-calls").string() + "\"\n"
                     "while [[ $# -gt 0 ]]; do\n  [[ $1 == -B ]] && mkdir -p \"$2\"\n"
                     "  if [[ $1 == --build ]]; then\n    echo '[1/2] Building CXX object fake.o'\n"
                     "    [[ -f \"" + (dir_ / "build-fails").string() + "\" ]] && { echo 'fake.cpp:1: error: boom'; "
                     "echo 'FAILED: fake.o'; exit 1; }\n"
                     "    echo '[2/2] Linking CXX executable fake'\n  fi\n  shift\ndone\nexit 0\n");
    // Not root: sudo runs the command as it is (the stand-ins need no privileges).
    write_executable(bin / "sudo", "#!/bin/bash\nexec \"$@\"\n");
    std::ofstream(dir_ / "installed");
  }

  void set_installed(const std::vector<std::string>& names) {
    std::ofstream out(dir_ / "installed");
    for (const auto& n : names) out << n << "\n";
  }

  SetupRun run_setup() {
    const std::string command = "PATH='" + (dir_ / "bin").string() + "':\"$PATH\" timeout 60 bash '" +
                                (dir_ / "repo/deploy/setup.sh").string() + "' > '" + (dir_ / "output").string() + "' 2>&1";
    const int raw = std::system(command.c_str());
    SetupRun run;
    run.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    run.output = read_text(dir_ / "output");
    run.apt_calls = read_text(dir_ / "apt-calls");
    run.cmake_calls = read_text(dir_ / "cmake-calls");
    return run;
  }

  // The package names of the one `apt-get install` call (empty when there was none).
  static std::set<std::string> installed_by_apt(const SetupRun& run) {
    std::istringstream in(run.apt_calls);
    std::set<std::string> names;
    int install_calls = 0;
    for (std::string line; std::getline(in, line);) {
      const auto w = words(line);
      if (w.empty() || w[0] != "install") continue;
      ++install_calls;
      for (std::size_t i = 1; i < w.size(); ++i)
        if (w[i][0] != '-') names.insert(w[i]);
    }
    EXPECT_LE(install_calls, 1) << "apt-get install calls: " << install_calls << "\n" << run.apt_calls;
    return names;
  }

  // setup.sh went on to configure the copied checkout's build folder.
  void expect_configured(const SetupRun& run) {
    EXPECT_NE(run.cmake_calls.find("-S " + (dir_ / "repo").string() + " -B " + (dir_ / "repo/build").string()),
              std::string::npos)
        << "cmake calls:\n" << run.cmake_calls << "output:\n" << run.output;
    EXPECT_NE(run.cmake_calls.find("--build " + (dir_ / "repo/build").string()), std::string::npos) << run.cmake_calls;
  }

  fs::path dir_;
};

TEST_F(SetupScript, NothingInstalledInstallsEveryPackageThenConfigures) {
  const auto packages = project_packages();
  ASSERT_GE(packages.size(), 10u);
  const SetupRun run = run_setup();
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_EQ(installed_by_apt(run), std::set<std::string>(packages.begin(), packages.end())) << run.apt_calls;
  EXPECT_NE(run.apt_calls.find("update"), std::string::npos) << "apt-get update before installing: " << run.apt_calls;
  expect_configured(run);
  // One line per phase, from the first.
  for (const char* phase : {"setup: checking", "setup: installing", "setup: configuring", "setup: building"})
    EXPECT_NE(run.output.find(phase), std::string::npos) << "phase line '" << phase << "' missing:\n" << run.output;
  EXPECT_NE(run.output.find("[2/2]"), std::string::npos) << "build progress count missing:\n" << run.output;
}

TEST_F(SetupScript, SomeInstalledInstallsExactlyTheMissingOnes) {
  const auto packages = project_packages();
  std::vector<std::string> present, absent;
  for (std::size_t i = 0; i < packages.size(); ++i) (i % 2 ? present : absent).push_back(packages[i]);
  set_installed(present);
  const SetupRun run = run_setup();
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_EQ(installed_by_apt(run), std::set<std::string>(absent.begin(), absent.end())) << run.apt_calls;
  expect_configured(run);
}

TEST_F(SetupScript, AllInstalledCallsNoApt) {
  set_installed(project_packages());
  const SetupRun run = run_setup();
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_EQ(run.apt_calls, "") << "apt-get was called with every package installed";
  expect_configured(run);
}

TEST_F(SetupScript, AptFailureNamesThePackagesAndAptsErrorAndFails) {
  const auto packages = project_packages();
  set_installed({packages.begin() + 2, packages.end()});
  std::ofstream(dir_ / "apt-fails");
  const SetupRun run = run_setup();
  EXPECT_NE(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("could not install " + packages[0] + " " + packages[1]), std::string::npos)
      << "the message names the missing packages:\n" << run.output;
  EXPECT_NE(run.output.find("Temporary failure resolving 'deb.debian.org'"), std::string::npos)
      << "apt's own error is shown:\n" << run.output;
  EXPECT_EQ(run.cmake_calls, "") << "nothing is configured after a failed install";
}

TEST_F(SetupScript, BuildFailureShowsTheErrorAndFails) {
  set_installed(project_packages());
  std::ofstream(dir_ / "build-fails");
  const SetupRun run = run_setup();
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("the build failed"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("fake.cpp:1: error: boom"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find((dir_ / "repo/build/setup.log").string()), std::string::npos)
      << "the whole log's path is printed:\n" << run.output;
}

// common.sh's trap: a deploy script that set -e ends names the failing command and its line.
TEST_F(SetupScript, ScriptFailureNamesTheCommandAndLine) {
  write_executable(dir_ / "repo/deploy/fails.sh",
                   "#!/usr/bin/env bash\nset -euo pipefail\nsource \"$(dirname \"$0\")/common.sh\"\n"
                   "echo before\nls /l2f-no-such-path\necho after\n");
  const std::string command = "bash '" + (dir_ / "repo/deploy/fails.sh").string() + "' > '" +
                              (dir_ / "output").string() + "' 2>&1";
  const int raw = std::system(command.c_str());
  const std::string output = read_text(dir_ / "output");
  EXPECT_NE(WEXITSTATUS(raw), 0) << output;
  EXPECT_NE(output.find("'ls /l2f-no-such-path' failed with exit status 2 (fails.sh line 5)"), std::string::npos)
      << output;
  EXPECT_EQ(output.find("after"), std::string::npos) << output;
}

// common.sh's l2f_alive and l2f_stop_pid_files: a process that exited but that its parent has
// not reaped (a zombie; an orphan of start-*.sh under an init that reaps late) has stopped, and
// the stop returns at once instead of polling until its timeout; a running one is alive and is
// stopped by SIGTERM.
TEST_F(SetupScript, AnUnreapedExitedProcessCountsAsStopped) {
  // `exec sleep` replaces the shell that started the child with a program that never waits, so
  // the child, which exits only once that has happened ("go"), stays a zombie for the 20 s.
  write_executable(dir_ / "repo/deploy/zombie.sh",
                   "#!/usr/bin/env bash\nset -euo pipefail\nsource \"$(dirname \"$0\")/common.sh\"\n"
                   "bash -c 'while [[ ! -e \"$2\" ]]; do sleep 0.01; done & echo $! > \"$1\"; exec sleep 20' _ "
                   "\"$1/child.pid\" \"$1/go\" &\nparent=$!\n"
                   "for i in $(seq 200); do [[ -s \"$1/child.pid\" && $(cat /proc/$parent/comm) == sleep ]] && break; "
                   "sleep 0.05; done\n"
                   "touch \"$1/go\"\nchild=$(cat \"$1/child.pid\")\n"
                   "for i in $(seq 100); do [[ $(awk '{print $3}' /proc/$child/stat 2>/dev/null) == Z ]] && break; sleep 0.05; done\n"
                   "kill -0 \"$child\" && echo \"signalable zombie\"\n"
                   "l2f_alive \"$child\" && echo \"zombie alive\" || echo \"zombie stopped\"\n"
                   "l2f_alive \"$parent\" && echo \"parent alive\"\n"
                   "echo \"$child\" > \"$1/zombie.pid\"\n"
                   "start=$SECONDS\nl2f_stop_pid_files 10 \"$1/zombie.pid\"\n"
                   "(( SECONDS - start <= 1 )) && echo \"zombie stop at once\" || echo \"zombie stop took $((SECONDS - start)) s\"\n"
                   "echo \"$parent\" > \"$1/parent.pid\"\n"
                   "l2f_stop_pid_files 10 \"$1/parent.pid\"\n"
                   "l2f_alive \"$parent\" && echo \"parent still alive\" || echo \"parent stopped\"\n");
  const std::string command = "bash '" + (dir_ / "repo/deploy/zombie.sh").string() + "' '" + dir_.string() +
                              "' > '" + (dir_ / "output").string() + "' 2>&1";
  const int raw = std::system(command.c_str());
  const std::string output = read_text(dir_ / "output");
  EXPECT_EQ(WEXITSTATUS(raw), 0) << output;
  EXPECT_NE(output.find("signalable zombie"), std::string::npos) << "kill -0 alone counts the zombie:\n" << output;
  EXPECT_NE(output.find("zombie stopped"), std::string::npos) << output;
  EXPECT_NE(output.find("parent alive"), std::string::npos) << output;
  // Within a second (whole seconds of bash's clock) of the stop's 10 s timeout.
  EXPECT_NE(output.find("zombie stop at once"), std::string::npos) << output;
  EXPECT_NE(output.find("parent stopped"), std::string::npos) << output;
}

}  // namespace
