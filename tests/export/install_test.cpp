// `cmake --install` of this build gives a prefix another project can use: find_package(l2f)
// finds it, l2f_export_header() runs the installed l2f-export at build time, and the exported
// header compiles as C99 and passes its self-test (tests/data/consumer/). The installed Python
// reader finds the installed policy.proto.
#include "../support/shell.hpp"
#include "../support/test_policy.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "l2f/environment.hpp"
#include "l2f/policy.hpp"

namespace l2f::policy {
namespace {

using test::quoted;
using test::run_command;

TEST(Install, AConsumerProjectFindsL2fAndBuildsAnExportedHeader) {
  const std::string dir = test::scratch_directory("l2f-install-test");
  const std::string build = std::filesystem::path(L2F_BIN_DIR).parent_path().string();
  const auto installed = run_command("cmake --install " + quoted(build) + " --prefix " + quoted(dir + "/prefix"));
  ASSERT_EQ(installed.status, 0) << installed.output;
  for (const char* file : {"bin/l2f-export", "lib/cmake/l2f/l2fConfig.cmake", "share/l2f/idl/policy.idl",
                           "share/l2f/idl/WIRE.md", "share/l2f/idl/ros2/l2f/msg/PolicySnapshot.msg",
                           "share/l2f/proto/policy.proto", "share/l2f/python/l2f_policy.py"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/prefix/" + file)) << "not installed: " << file;

  SnapshotInfo info;
  info.run_id = "consumer-run";
  info.policy_version = 12;
  save_snapshot(test::random_actor_snapshot(
                    {{64, nn::Activation::kTanh}, {64, nn::Activation::kTanh}, {4, nn::Activation::kTanh}}, 11, info),
                dir + "/policy.pb");

  const auto configured = run_command("cmake -S " + quoted(std::string(L2F_TEST_DATA_DIR) + "/consumer") + " -B " +
                                      quoted(dir + "/consumer") + " -G Ninja -DCMAKE_C_COMPILER=" +
                                      quoted(L2F_C_COMPILER) + " -DCMAKE_PREFIX_PATH=" + quoted(dir + "/prefix") +
                                      " -DPOLICY=" + quoted(dir + "/policy.pb"));
  ASSERT_EQ(configured.status, 0) << configured.output;
  const auto built = run_command("cmake --build " + quoted(dir + "/consumer"));
  ASSERT_EQ(built.status, 0) << built.output;
  const auto ran = run_command(quoted(dir + "/consumer/consumer"));
  EXPECT_EQ(ran.status, 0) << ran.output;
  EXPECT_NE(ran.output.find("run consumer-run version 12 self_test 1"), std::string::npos) << ran.output;
  // The installed follower: its headers and library alone build a flight-stack program, whose
  // gates refuse an empty policy.
  const auto follower = run_command(quoted(dir + "/consumer/follower_consumer"));
  EXPECT_EQ(follower.status, 0) << follower.output;
  EXPECT_NE(follower.output.find("follower rejected "), std::string::npos) << follower.output;
  EXPECT_EQ(follower.output.find("follower rejected nothing"), std::string::npos) << follower.output;

  if (std::filesystem::exists("/usr/bin/python3")) {
    const auto python = run_command("/usr/bin/python3 " + quoted(dir + "/prefix/share/l2f/python/l2f_policy.py") + " " +
                                    quoted(dir + "/policy.pb"));
    EXPECT_EQ(python.status, 0) << "the installed Python reader:\n" << python.output;
  }
}

}  // namespace
}  // namespace l2f::policy
