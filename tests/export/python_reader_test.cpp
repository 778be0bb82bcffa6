// export/python/l2f_policy.py, the Python reader of policy snapshots: it reproduces a snapshot's
// test action within 1e-5 (tanh, and relu / FAST_TANH / identity), verifies the checksum, and
// names the Debian package when numpy or protobuf is missing.
#include "../support/shell.hpp"
#include "../support/test_policy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "l2f/environment.hpp"
#include "l2f/policy.hpp"

namespace l2f::policy {
namespace {

using test::quoted;
using test::run_command;

const std::string kReader = std::string(L2F_SOURCE_DIR) + "/export/python/l2f_policy.py";
// Debian's interpreter, the one python3-numpy and python3-protobuf install for (a python3 of
// pyenv or a venv earlier on PATH would not see them).
const std::string kPython =
    std::filesystem::exists("/usr/bin/python3") ? std::string("/usr/bin/python3") : std::string("python3");

SnapshotInfo reader_info() {
  SnapshotInfo info;
  info.run_id = "python-reader-test";
  info.policy_version = 9;
  return info;
}

PolicySnapshot snapshot_of(const std::vector<nn::LayerSpec>& layers, std::uint64_t seed) {
  return test::random_actor_snapshot(layers, seed, reader_info());
}

// The Debian packages the reader needs are there (else the test fails naming them).
void expect_python_packages() {
  for (const auto& [module, package] : {std::pair{"numpy", "python3-numpy"}, std::pair{"google.protobuf", "python3-protobuf"}}) {
    const auto r = run_command(kPython + " -c 'import " + module + "'");
    ASSERT_EQ(r.status, 0) << kPython << " cannot import " << module << ": install the Debian package " << package
                           << " (deploy/debian-packages.txt)\n" << r.output;
  }
}

// The action printed on the reader's line that starts with `label`.
std::vector<float> printed_action(const std::string& output, const std::string& label) {
  std::vector<float> values;
  const auto at = output.find(label);
  if (at == std::string::npos) return values;
  std::istringstream line(output.substr(at + label.size(), output.find('\n', at) - at - label.size()));
  for (float v; line >> v;) values.push_back(v);
  return values;
}

void expect_reproduces_test_action(const PolicySnapshot& s, const std::string& name) {
  ASSERT_NO_FATAL_FAILURE(expect_python_packages());
  const std::string dir = test::scratch_directory("l2f-python-reader-" + name);
  save_snapshot(s, dir + "/policy.pb");
  const auto r = run_command(kPython + " " + quoted(kReader) + " " + quoted(dir + "/policy.pb"));
  EXPECT_EQ(r.status, 0) << name << ":\n" << r.output;
  EXPECT_NE(r.output.find(": match"), std::string::npos) << r.output;
  const auto computed = printed_action(r.output, "test action computed:");
  ASSERT_EQ(computed.size(), 4u) << "actions printed:\n" << r.output;
  for (int i = 0; i < 4; ++i)
    EXPECT_NEAR(computed[static_cast<std::size_t>(i)], s.test_action(i), 1e-5)
        << name << ": Python test action " << i << " vs the snapshot's";
}

TEST(PythonReader, ReproducesThePaperActorsTestAction) {
  expect_reproduces_test_action(
      snapshot_of({{64, nn::Activation::kTanh}, {64, nn::Activation::kTanh}, {4, nn::Activation::kTanh}}, 1), "tanh");
}

TEST(PythonReader, ReproducesReluFastTanhIdentity) {
  // FAST_TANH beyond its +-3 clamp as well.
  expect_reproduces_test_action(test::mixed_activation_snapshot(2, reader_info()), "mixed");
}

TEST(PythonReader, RefusesABadChecksumAndAMissingFile) {
  ASSERT_NO_FATAL_FAILURE(expect_python_packages());
  const std::string dir = test::scratch_directory("l2f-python-reader-bad");
  auto s = snapshot_of({{16, nn::Activation::kTanh}, {4, nn::Activation::kTanh}}, 3);
  s.set_checksum_crc32(s.checksum_crc32() ^ 1u);
  save_snapshot(s, dir + "/bad.pb");
  const auto bad = run_command(kPython + " " + quoted(kReader) + " " + quoted(dir + "/bad.pb"));
  EXPECT_EQ(bad.status, 1) << bad.output;
  EXPECT_NE(bad.output.find("checksum mismatch"), std::string::npos) << bad.output;
  const auto missing = run_command(kPython + " " + quoted(kReader) + " " + quoted(dir + "/none.pb"));
  EXPECT_EQ(missing.status, 1) << missing.output;
  EXPECT_NE(missing.output.find("none.pb"), std::string::npos) << missing.output;
  const auto usage = run_command(kPython + " " + quoted(kReader) + " --no-such-flag");
  EXPECT_EQ(usage.status, 2) << usage.output;
}

TEST(PythonReader, NamesTheDebianPackageWhenNumpyIsMissing) {
  // A numpy that cannot be imported, first on the path.
  const std::string dir = test::scratch_directory("l2f-python-reader-nonumpy");
  std::filesystem::create_directories(dir + "/numpy");
  test::run_command("echo 'raise ImportError(\"hidden by the test\")' > " + quoted(dir + "/numpy/__init__.py"));
  const auto r = run_command("PYTHONPATH=" + quoted(dir) + " " + kPython + " " + quoted(kReader) + " x.pb");
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("python3-numpy"), std::string::npos) << "the message names the package:\n" << r.output;
}

}  // namespace
}  // namespace l2f::policy
