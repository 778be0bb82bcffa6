// The listener behind scratch_directory.hpp.
#include "scratch_directory.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <system_error>
#include <vector>

namespace l2f::test {
namespace {

namespace fs = std::filesystem;

struct Registry {
  std::mutex mutex;
  std::vector<fs::path> of_test;     // made while a test ran
  std::vector<fs::path> of_program;  // made outside any test
};

Registry& registry() {
  static Registry r;
  return r;
}

void remove_or_keep(std::vector<fs::path>& dirs, bool failed, const char* what) {
  for (const fs::path& dir : dirs) {
    if (failed) {
      std::fprintf(stderr, "[scratch] %s failed: its files are kept in %s\n", what, dir.c_str());
      continue;
    }
    std::error_code error;
    fs::remove_all(dir, error);
    if (error) std::fprintf(stderr, "[scratch] cannot remove %s: %s\n", dir.c_str(), error.message().c_str());
  }
  dirs.clear();
}

class ScratchCleaner : public ::testing::EmptyTestEventListener {
  void OnTestEnd(const ::testing::TestInfo& info) override {
    std::lock_guard lock(registry().mutex);
    const std::string name = std::string(info.test_suite_name()) + "." + info.name();
    remove_or_keep(registry().of_test, info.result()->Failed(), name.c_str());
  }
  void OnTestProgramEnd(const ::testing::UnitTest& unit) override {
    std::lock_guard lock(registry().mutex);
    remove_or_keep(registry().of_test, unit.Failed(), "the test program");
    remove_or_keep(registry().of_program, unit.Failed(), "the test program");
  }
};

// Registered before main() runs: GoogleTest owns and deletes the listener.
[[maybe_unused]] const bool registered = [] {
  ::testing::UnitTest::GetInstance()->listeners().Append(new ScratchCleaner);
  return true;
}();

}  // namespace

std::string scratch_directory(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / (name + "-" + std::to_string(::getpid()));
  std::lock_guard lock(registry().mutex);
  auto& list = ::testing::UnitTest::GetInstance()->current_test_info() != nullptr ? registry().of_test
                                                                                   : registry().of_program;
  if (std::find(list.begin(), list.end(), dir) != list.end()) return dir.string();
  fs::remove_all(dir);
  fs::create_directories(dir);
  list.push_back(dir);
  return dir.string();
}

}  // namespace l2f::test
