// l2f-export (export/include/l2f/export/export.hpp): the C99 header compiles alone with the
// system C compiler under -std=c99 -pedantic -Werror, reproduces the C++ runtime
// (l2f::policy::PolicyRunner) on 1,000 random observations for every activation, and passes its
// own self-test; the JSON form reads back to the same snapshot; bad input fails with status 1,
// usage errors with 2.
#include "../support/file_bytes.hpp"
#include "../support/shell.hpp"
#include "../support/test_policy.hpp"
#include "l2f/export/export.hpp"

#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "l2f/environment.hpp"
#include "l2f/policy.hpp"
#include "l2f/rng.hpp"

namespace l2f::exporter {
namespace {

using test::quoted;
using test::run_command;

const std::string kExport = std::string(L2F_BIN_DIR) + "/l2f-export";

policy::SnapshotInfo export_info() {
  policy::SnapshotInfo info;
  info.run_id = "export-test \"run\"";
  info.policy_version = 41;
  info.training_step = 1'000'000;
  info.environment_hash = 0xfedcba9876543210ULL;
  info.hover_throttle = 0.664417;
  return info;
}

// The paper's actor (146 -> 64 -> 64 -> 4, tanh).
policy::PolicySnapshot paper_snapshot() {
  return test::random_actor_snapshot(
      {{64, nn::Activation::kTanh}, {64, nn::Activation::kTanh}, {4, nn::Activation::kTanh}}, 3, export_info());
}

// Every other activation: relu, FAST_TANH (with inputs beyond its +-3 clamp) and identity.
policy::PolicySnapshot mixed_snapshot() { return test::mixed_activation_snapshot(5, export_info()); }

// A C program around the exported header: reads observations (raw float32) from argv[1],
// writes the actions to argv[2], prints the self-test result and the cost of one call as JSON
// (CPU time of the process, so that other builds sharing the cores do not inflate it).
// A second translation unit includes the header too (static inline: no duplicate symbols).
constexpr const char* kMainC = R"(#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "actor.h"

int other_translation_unit_self_test(void);

int main(int argc, char **argv) {
  float observation[L2F_POLICY_OBSERVATION_SIZE], action[L2F_POLICY_ACTION_SIZE];
  FILE *in, *out;
  struct timespec t0, t1;
  long calls = 20000, k;
  volatile float sink = 0.0f;
  double ns;
  if (argc != 3) return 2;
  in = fopen(argv[1], "rb");
  out = fopen(argv[2], "wb");
  if (!in || !out) return 2;
  while (fread(observation, sizeof observation, 1, in) == 1) {
    l2f_policy_act(observation, action);
    fwrite(action, sizeof action, 1, out);
  }
  fclose(in);
  fclose(out);
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t0);
  for (k = 0; k < calls; ++k) {
    observation[0] = (float)(k % 100) * 0.001f;
    l2f_policy_act(observation, action);
    sink += action[0];
  }
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t1);
  ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (double)calls;
  printf("{\"self_test\": %d, \"other_unit_self_test\": %d, \"ns_per_call\": %.1f}\n", l2f_policy_self_test(),
         other_translation_unit_self_test(), ns);
  return 0;
}
)";
constexpr const char* kOtherC = R"(#include "actor.h"
int other_translation_unit_self_test(void) { return l2f_policy_self_test(); }
)";

struct CRun {
  std::vector<float> actions;
  nlohmann::json report;
};

// Exports `snapshot` through the l2f-export program, compiles it as C99 and runs it on
// `observations` (each observation_size floats).
CRun run_exported_c(const policy::PolicySnapshot& snapshot, const std::vector<float>& observations,
                    const std::string& name) {
  const std::string dir = test::scratch_directory("l2f-export-test-" + name);
  policy::save_snapshot(snapshot, dir + "/policy.pb");
  const auto exported = run_command(kExport + " --policy " + quoted(dir + "/policy.pb") + " --format c-header --out " +
                                    quoted(dir + "/actor.h"));
  EXPECT_EQ(exported.status, 0) << exported.output;
  test::write_bytes(dir + "/main.c", kMainC);
  test::write_bytes(dir + "/other.c", kOtherC);
  // The header alone first, as its own translation unit.
  const std::string flags = "-std=c99 -Wall -Wextra -Werror -pedantic -O2";
  const auto alone = run_command(std::string(L2F_C_COMPILER) + " " + flags + " -x c -c " + quoted(dir + "/actor.h") +
                                 " -o " + quoted(dir + "/alone.o"));
  EXPECT_EQ(alone.status, 0) << "the header alone does not compile as C99:\n" << alone.output;
  const auto compiled = run_command(std::string(L2F_C_COMPILER) + " " + flags + " -I " + quoted(dir) + " " +
                                    quoted(dir + "/main.c") + " " + quoted(dir + "/other.c") + " -lm -o " +
                                    quoted(dir + "/actor_test"));
  EXPECT_EQ(compiled.status, 0) << "the exported header does not compile as C99:\n" << compiled.output;
  CRun r;
  if (compiled.status != 0) return r;
  test::write_bytes(dir + "/observations.f32",
                    std::string(reinterpret_cast<const char*>(observations.data()), observations.size() * sizeof(float)));
  const auto ran = run_command(quoted(dir + "/actor_test") + " " + quoted(dir + "/observations.f32") + " " +
                               quoted(dir + "/actions.f32"));
  EXPECT_EQ(ran.status, 0) << ran.output;
  const std::string bytes = test::read_bytes(dir + "/actions.f32");
  r.actions.resize(bytes.size() / sizeof(float));
  std::memcpy(r.actions.data(), bytes.data(), r.actions.size() * sizeof(float));
  r.report = nlohmann::json::parse(ran.output, nullptr, false);
  std::filesystem::remove_all(dir);
  return r;
}

// 1,000 observations: uniform in +-1 (the action history's range), with p, v, w scaled to
// their flight ranges and R left random (the network does not care that it is not a rotation).
std::vector<float> random_observations(int count, int size) {
  Rng rng(17);
  std::vector<float> obs(static_cast<std::size_t>(count * size));
  for (int k = 0; k < count; ++k)
    for (int i = 0; i < size; ++i) {
      const double scale = i >= layout::kLinearVelocity && i < layout::kActionHistory ? 3.0 : 1.0;
      obs[static_cast<std::size_t>(k * size + i)] = static_cast<float>(scale * rng.uniform(-1, 1));
    }
  return obs;
}

void expect_c_matches_runtime(const policy::PolicySnapshot& snapshot, const std::string& name) {
  const int size = static_cast<int>(snapshot.observation_size());
  const int count = 1000;
  const std::vector<float> obs = random_observations(count, size);
  const CRun c = run_exported_c(snapshot, obs, name);
  ASSERT_EQ(c.actions.size(), static_cast<std::size_t>(count * 4)) << "actions the C program wrote";
  policy::PolicyRunner runner(snapshot);
  double worst = 0;
  int worst_at = -1;
  for (int k = 0; k < count; ++k) {
    float action[4];
    runner.act(obs.data() + static_cast<std::size_t>(k * size), action);
    for (int i = 0; i < 4; ++i) {
      const double d = std::abs(double(action[i]) - double(c.actions[static_cast<std::size_t>(k * 4 + i)]));
      if (!(d <= worst)) {
        worst = d;
        worst_at = k;
      }
    }
  }
  EXPECT_LE(worst, 1e-6) << name << ": largest |C - C++| action difference " << worst << " at observation "
                         << worst_at << " (of " << count << ")";
  ASSERT_TRUE(c.report.is_object()) << "the C program's report";
  EXPECT_EQ(c.report.value("self_test", -1), 1) << name << ": the header's self-test";
  EXPECT_EQ(c.report.value("other_unit_self_test", -1), 1) << name << ": self-test in a second translation unit";
  std::printf("{\"export_c\": \"%s\", \"max_abs_difference\": %.3g, \"ns_per_call_O2\": %.1f}\n", name.c_str(), worst,
              c.report.value("ns_per_call", -1.0));
}

TEST(CHeader, PaperActorMatchesTheRuntimeAndPassesItsSelfTest) {
  expect_c_matches_runtime(paper_snapshot(), "paper");
}

TEST(CHeader, ReluFastTanhIdentityMatchTheRuntime) {
  const auto s = mixed_snapshot();
  ASSERT_EQ(s.layers(1).activation(), policy::FAST_TANH);
  expect_c_matches_runtime(s, "mixed");
}

TEST(CHeader, StatesLayoutIdentityAndConstants) {
  const auto s = paper_snapshot();
  const std::string h = c_header(s);
  char checksum[64];
  std::snprintf(checksum, sizeof checksum, "#define L2F_POLICY_CHECKSUM_CRC32 0x%08X", s.checksum_crc32());
  for (const std::string& line :
       {std::string(checksum), std::string("#define L2F_POLICY_OBSERVATION_SIZE 146"),
        std::string("#define L2F_POLICY_ACTION_SIZE 4"), std::string("#define L2F_POLICY_OBS_ROTATION 3"),
        std::string("#define L2F_POLICY_OBS_LINEAR_VELOCITY 12"), std::string("#define L2F_POLICY_OBS_ANGULAR_VELOCITY 15"),
        std::string("#define L2F_POLICY_OBS_ACTION_HISTORY 18"), std::string("#define L2F_POLICY_ACTION_HISTORY_LENGTH 32"),
        std::string("#define L2F_POLICY_ACTION_HISTORY_RATE_HZ 100.0"),
        std::string("#define L2F_POLICY_POSITION_OFFSET_CLIP_M 0.59999999999999998"),
        std::string("#define L2F_POLICY_POLICY_VERSION 41ull"),
        std::string("#define L2F_POLICY_RUN_ID \"export-test \\\"run\\\"\""),
        std::string("#define L2F_POLICY_ENVIRONMENT_HASH 0xFEDCBA9876543210ull"),
        std::string("static const float l2f_policy_layer0_weights[9344]")})
    EXPECT_NE(h.find(line), std::string::npos) << "header lacks: " << line;
  EXPECT_EQ(h.find("#include", h.find("#include <math.h>") + 1), std::string::npos) << "a second #include";
  EXPECT_NE(c_header(s, {"quad_b", ""}).find("static inline void quad_b_act("), std::string::npos) << "--prefix";
  EXPECT_THROW(c_header(s, {"9lives", ""}), ExportError) << "a prefix that is not a C identifier";
}

TEST(Json, ReadsBackToTheSameSnapshot) {
  const auto s = paper_snapshot();
  const std::string text = json(s);
  const auto parsed = nlohmann::json::parse(text);
  EXPECT_EQ(parsed.at("run_id"), s.run_id());
  EXPECT_EQ(parsed.at("layers").size(), 3u) << "layers in the JSON";
  EXPECT_EQ(parsed.at("layers")[0].at("weights").size(), 146u * 64u) << "layer 0 weights in the JSON";
  policy::PolicySnapshot back;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(text, &back).ok());
  EXPECT_EQ(back.SerializeAsString(), s.SerializeAsString()) << "JSON -> message differs from the snapshot";
  EXPECT_NO_THROW(policy::verify_snapshot(back));
}

TEST(Cli, BadInputIsStatusOneAndUsageErrorsTwo) {
  const std::string dir = test::scratch_directory("l2f-export-cli");
  const auto missing = run_command(kExport + " --policy " + quoted(dir + "/none.pb") + " --out " + quoted(dir + "/a.h"));
  EXPECT_EQ(missing.status, 1) << missing.output;
  EXPECT_NE(missing.output.find("none.pb"), std::string::npos) << "names the missing file:\n" << missing.output;

  auto s = paper_snapshot();
  s.mutable_layers(0)->set_weights(5, s.layers(0).weights(5) + 0.25f);
  policy::save_snapshot(s, dir + "/corrupt.pb");
  const auto corrupt = run_command(kExport + " --policy " + quoted(dir + "/corrupt.pb") + " --out " +
                                   quoted(dir + "/a.h"));
  EXPECT_EQ(corrupt.status, 1) << corrupt.output;
  EXPECT_NE(corrupt.output.find("checksum mismatch"), std::string::npos) << corrupt.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.h")) << "a header written from a corrupt snapshot";

  policy::save_snapshot(paper_snapshot(), dir + "/good.pb");
  const auto format = run_command(kExport + " --policy " + quoted(dir + "/good.pb") + " --format yaml --out " +
                                  quoted(dir + "/a.h"));
  EXPECT_EQ(format.status, 2) << format.output;
  EXPECT_NE(format.output.find("yaml"), std::string::npos) << "names the unknown format:\n" << format.output;
  EXPECT_THROW(parse_format("yaml"), ExportError);

  const auto no_out = run_command(kExport + " --policy " + quoted(dir + "/good.pb"));
  EXPECT_EQ(no_out.status, 2) << no_out.output;

  const auto good = run_command(kExport + " --policy " + quoted(dir + "/good.pb") + " --format json --out " +
                                quoted(dir + "/p.json"));
  EXPECT_EQ(good.status, 0) << good.output;
  EXPECT_EQ(test::read_bytes(dir + "/p.json"), json(paper_snapshot())) << "l2f-export --format json";
}

}  // namespace
}  // namespace l2f::exporter
