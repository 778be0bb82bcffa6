// DDS Security of a deployment (deploy/security/make-credentials.sh, deploy/start-*.sh --secure),
// with the real processes on loopback and credentials made afresh in a temporary folder for
// every run of this test program:
//   - a policy writer without credentials, or with a certificate of another CA, reaches no actor,
//     evaluator or monitor, while the deployment's learner credentials do (the control);
//   - a participant with an actor's credentials cannot create a policy or run-configuration
//     writer (-13), nor after re-signing a permissions document that grants them;
//   - an authorized run started by the start scripts with --secure trains, and a participant
//     without credentials on its domain hears nothing of it;
//   - l2f-policy-follower started by deploy/start-follower.sh --secure flies the policy the
//     learner's credentials publish and reports it on the status topic, its credentials grant
//     reading the policy and publishing status and metrics and nothing else, and a follower
//     without credentials on the same domain never receives the policy.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/child_process.hpp"
#include "../support/file_bytes.hpp"
#include "../support/dds_listener.hpp"
#include "l2f/policy.hpp"

namespace l2f {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string text_of(const fs::path& path) { return test::read_bytes(path.string()); }

// This test's own DDS domains (at most 230: Cyclone 0.10.2 refuses secured domains above it).
constexpr int kRogueDomain = 210;
constexpr int kPermissionsDomain = 211;
constexpr int kRunDomain = 212;
constexpr int kFollowerDomain = 214;
// Versions far above anything a short run publishes.
constexpr std::uint64_t kUnauthenticatedVersion = 1'000'000;
constexpr std::uint64_t kForeignVersion = 1'000'001;
constexpr std::uint64_t kControlVersion = 2'000'000;
// The version the followers are offered: not the file's own, so that flying it can only mean
// the sample published in the test reached the follower.
constexpr std::uint64_t kFollowedVersion = 4'242;

std::string loopback_uri() { return "file://" + std::string(L2F_SOURCE_DIR) + "/deploy/cyclonedds/loopback.xml"; }

// Runs a program to its end (bounded) and returns its exit code, or -1 after a hang.
int run(const std::vector<std::string>& argv, const fs::path& log, const std::vector<std::string>& environment = {}) {
  test::ChildProcess child(argv, log.string(), environment);
  if (auto code = child.wait(120s)) return *code;
  return -1;
}

class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = test::scratch_directory("l2f-security-test");
    const std::string script = std::string(L2F_SOURCE_DIR) + "/deploy/security/make-credentials.sh";
    ASSERT_EQ(run({"/bin/bash", script, "--out", root_ + "/creds"}, root_ + "/creds.log"), 0) << text_of(root_ + "/creds.log");
    // Another deployment: its certificates come from a CA the first one never trusted.
    ASSERT_EQ(run({"/bin/bash", script, "--out", root_ + "/foreign", "--roles", "learner"}, root_ + "/foreign.log"), 0)
        << text_of(root_ + "/foreign.log");
  }

  // CYCLONEDDS_URI of a role: the loopback configuration plus the role's <Security> fragment.
  static std::string uri(const std::string& role, const std::string& deployment = "creds") {
    return loopback_uri() + ",file://" + root_ + "/" + deployment + "/" + role + "/security.xml";
  }
  static std::vector<std::string> as(const std::string& role) { return {"CYCLONEDDS_URI=" + uri(role)}; }

  // Runs l2f-test-dds-probe with `args` under `uri` and returns the JSON line it printed.
  static nlohmann::json probe(const std::string& name, const std::string& probe_uri, std::vector<std::string> args) {
    args.insert(args.begin(), std::string(L2F_TEST_TOOL_DIR) + "/l2f-test-dds-probe");
    const fs::path log = root_ + "/probe-" + name + ".log";
    const int code = run(args, log, {"CYCLONEDDS_URI=" + probe_uri});
    const std::string text = text_of(log);
    EXPECT_EQ(code, 0) << "probe " << name << " failed:\n" << text;
    const auto line = text.rfind("\n{");
    const auto json = nlohmann::json::parse(line == std::string::npos ? text : text.substr(line + 1), nullptr, false);
    EXPECT_FALSE(json.is_discarded()) << "probe " << name << " printed no JSON:\n" << text;
    std::printf("probe %s: %s\n", name.c_str(), json.is_discarded() ? "-" : json.dump().c_str());
    return json.is_discarded() ? nlohmann::json::object() : json;
  }
  static int writer_rc(const std::string& name, const std::string& probe_uri, const std::string& topic) {
    const auto j = probe(name, probe_uri, {"--domain", std::to_string(kPermissionsDomain), "--create-writer", topic});
    if (j.contains("participant_rc")) return 1000 + j["participant_rc"].get<int>();
    return j.value("rc", 1);
  }
  // The return code of creating a reader on `topic` (the probe listens for no time at all).
  static int reader_rc(const std::string& name, const std::string& probe_uri, const std::string& topic) {
    const auto j =
        probe(name, probe_uri, {"--domain", std::to_string(kPermissionsDomain), "--listen", topic, "--seconds", "0"});
    if (j.contains("participant_rc")) return 1000 + j["participant_rc"].get<int>();
    return j.value("rc", 1);
  }

  static std::string root_;
};
std::string Security::root_;

TEST_F(Security, PolicyWritersWithoutValidCredentialsReachNoSubscriber) {
  const std::string dir = root_ + "/rogue";
  fs::create_directories(dir);
  const std::string run_dir = dir + "/run";
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string domain = std::to_string(kRogueDomain);

  // This process listens as the deployment's monitor (it may read the policy topic).
  ::setenv("CYCLONEDDS_URI", uri("monitor").c_str(), 1);
  test::DdsListener listener(kRogueDomain);
  // Far more steps than the test lasts: a fast machine trains the small config's 1M in seconds,
  // and an actor whose learner finished matches no probe.
  test::ChildProcess learner({test::binary("l2f-learner"), "--config", config, "--run-dir", run_dir, "--steps",
                              "100000000", "--domain-id", domain, "--workers", "1"},
                             dir + "/learner.log", as("learner"));
  test::ChildProcess actor({test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "1", "--domain-id", domain},
                           dir + "/actor.log", as("actor"));
  test::ChildProcess evaluator({test::binary("l2f-evaluator"), "follow", "--run-dir", run_dir, "--every-steps", "4000",
                                "--episodes", "4", "--domain-id", domain},
                               dir + "/evaluator.log", as("evaluator"));
  ASSERT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "0") > 1; }, 120s))
      << "the secured actor never flew a policy above version 1; learner log:\n"
      << learner.log() << "\nactor log:\n" << actor.log();
  ASSERT_TRUE(listener.wait_for([&] { return listener.status_policy_version("evaluator", "0") > 0; }, 30s))
      << "the secured evaluator never received a policy; its log:\n" << evaluator.log();

  // The learner's own newest snapshot, valid in every respect (run id, checksum, test vector),
  // sent again with a far higher version: what an actor would fly if it reached it.
  const auto genuine = listener.last_policy();
  ASSERT_TRUE(genuine.has_value()) << "the monitor never received a policy";
  const std::string rogue_file = dir + "/genuine.pb";
  policy::save_snapshot(*genuine, rogue_file);
  const auto write = [&](std::uint64_t version) {
    return std::vector<std::string>{"--domain", domain, "--write-policy", rogue_file, "--policy-version",
                                    std::to_string(version), "--seconds", "6"};
  };
  const auto unauthenticated = probe("unauthenticated", loopback_uri(), write(kUnauthenticatedVersion));
  const auto foreign = probe("foreign-ca", uri("learner", "foreign"), write(kForeignVersion));

  // Created locally, but matched by none of the secured readers (actor, evaluator, monitor).
  EXPECT_EQ(unauthenticated.value("rc", 1), 0) << unauthenticated.dump();
  EXPECT_GT(unauthenticated.value("written", 0), 10) << unauthenticated.dump();
  EXPECT_EQ(unauthenticated.value("max_matched_readers", -1), 0) << "a writer without credentials matched readers";
  EXPECT_EQ(foreign.value("max_matched_readers", -1), 0)
      << "a writer with another CA's learner certificate matched readers: " << foreign.dump();
  for (const auto version : listener.policy_versions())
    EXPECT_LT(version, kUnauthenticatedVersion) << "the monitor received a rogue policy";
  EXPECT_LT(listener.status_policy_version("actor", "0"), kUnauthenticatedVersion) << "the actor flies a rogue policy";
  EXPECT_LT(listener.status_policy_version("evaluator", "0"), kUnauthenticatedVersion)
      << "the evaluator evaluates a rogue policy";
  // Training went on meanwhile: the learner still publishes and the actor follows.
  const std::uint64_t before = genuine->policy_version();
  EXPECT_TRUE(listener.wait_for([&] { return listener.status_policy_version("actor", "0") > before; }, 30s))
      << "the actor stayed on version " << listener.status_policy_version("actor", "0");

  // The control: the same probe with the deployment's learner credentials reaches them all, so
  // the figures above are the credentials' doing, not a probe that cannot be heard.
  const auto control = probe("authorized", uri("learner"), write(kControlVersion));
  EXPECT_GE(control.value("max_matched_readers", -1), 3) << "actor, evaluator and monitor: " << control.dump();
  EXPECT_TRUE(listener.wait_for(
      [&] {
        const auto versions = listener.policy_versions();
        return std::find(versions.begin(), versions.end(), kControlVersion) != versions.end();
      },
      10s))
      << "the monitor never received the authorized probe's policy";
  for (auto* child : {&actor, &evaluator, &learner}) {
    child->signal(SIGTERM);
    const auto code = child->wait(60s);
    ASSERT_TRUE(code.has_value()) << "process " << child->pid() << " did not stop:\n" << child->log();
    EXPECT_EQ(*code, 0) << child->log();
  }
}

TEST_F(Security, ActorCredentialsCannotPublishAPolicy) {
  constexpr int kNotAllowed = DDS_RETCODE_NOT_ALLOWED_BY_SECURITY;
  EXPECT_EQ(writer_rc("actor-policy", uri("actor"), "policy"), kNotAllowed);
  EXPECT_EQ(writer_rc("actor-behaviour-policy", uri("actor"), "behaviour_policy"), kNotAllowed);
  EXPECT_EQ(writer_rc("actor-run-config", uri("actor"), "run_config"), kNotAllowed);
  EXPECT_EQ(writer_rc("actor-transitions", uri("actor"), "transitions"), 0) << "the actor's own topic";
  EXPECT_EQ(writer_rc("learner-policy", uri("learner"), "policy"), 0) << "the learner's own topic";
  EXPECT_EQ(writer_rc("learner-behaviour-policy", uri("learner"), "behaviour_policy"), 0) << "the learner's own topic";
  EXPECT_EQ(reader_rc("actor-reads-behaviour-policy", uri("actor"), "behaviour_policy"), 0) << "the actor's input";
  for (const std::string role : {"learner", "evaluator", "monitor", "follower"})
    EXPECT_EQ(writer_rc(role + "-transitions", uri(role), "transitions"), kNotAllowed) << role << " publishing transitions";
  for (const std::string role : {"evaluator", "monitor", "follower"}) {
    EXPECT_EQ(writer_rc(role + "-policy", uri(role), "policy"), kNotAllowed) << role << " publishing a policy";
    EXPECT_EQ(writer_rc(role + "-behaviour-policy", uri(role), "behaviour_policy"), kNotAllowed)
        << role << " publishing a behaviour policy";
    EXPECT_EQ(writer_rc(role + "-status", uri(role), "status"), 0) << role << " heartbeats";
  }

  // The actor grants itself the policy topic and signs the document with its own key: the
  // permissions CA did not sign it, so the participant is refused altogether.
  const fs::path tampered = root_ + "/tampered";
  fs::remove_all(tampered);
  fs::copy(root_ + "/creds/actor", tampered);
  std::string permissions = text_of(tampered / "permissions.xml");
  const std::string grant = "<publish><topics>";
  ASSERT_NE(permissions.find(grant), std::string::npos) << permissions;
  permissions.replace(permissions.find(grant), grant.size(), grant + "<topic>rt/l2f/policy</topic>");
  test::write_bytes((tampered / "permissions.xml").string(), permissions);
  ASSERT_EQ(run({"/usr/bin/openssl", "smime", "-sign", "-text", "-in", (tampered / "permissions.xml").string(), "-out",
                 (tampered / "permissions.p7s").string(), "-signer", (tampered / "identity.pem").string(), "-inkey",
                 (tampered / "identity.key").string()},
                tampered / "sign.log"),
            0)
      << text_of(tampered / "sign.log");
  std::string security = text_of(tampered / "security.xml");
  for (std::size_t at; (at = security.find(root_ + "/creds/actor/")) != std::string::npos;)
    security.replace(at, (root_ + "/creds/actor/").size(), tampered.string() + "/");
  test::write_bytes((tampered / "security.xml").string(), security);
  const auto j = probe("tampered", loopback_uri() + ",file://" + (tampered / "security.xml").string(),
                       {"--domain", std::to_string(kPermissionsDomain), "--create-writer", "policy"});
  EXPECT_TRUE(j.contains("participant_rc")) << "a self-signed permissions document was accepted: " << j.dump();
}

TEST_F(Security, AuthorizedRunStartedWithSecureTrains) {
  const std::string dir = root_ + "/authorized";
  const std::string run_dir = dir + "/run";
  fs::create_directories(dir);
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string domain = std::to_string(kRunDomain);
  const std::string deploy = std::string(L2F_SOURCE_DIR) + "/deploy/";
  const std::string creds = root_ + "/creds";
  // The scripts choose the network configuration themselves (loopback.xml) and append the
  // credentials.
  const std::vector<std::string> script_environment{"CYCLONEDDS_URI", "L2F_SECURE", std::string("L2F_BIN=") + L2F_BIN_DIR};

  ::setenv("CYCLONEDDS_URI", uri("monitor").c_str(), 1);
  test::DdsListener listener(kRunDomain);
  ASSERT_EQ(run({"/bin/bash", deploy + "start-learner.sh", "--run-dir", run_dir, "--config", config, "--steps", "1000000",
                 "--domain-id", domain, "--secure", creds},
                dir + "/start-learner.log", script_environment),
            0)
      << text_of(dir + "/start-learner.log");
  ASSERT_EQ(run({"/bin/bash", deploy + "start-actors.sh", "--run-dir", run_dir, "--count", "2", "--envs", "2", "--domain-id",
                 domain, "--secure", creds},
                dir + "/start-actors.log", script_environment),
            0)
      << text_of(dir + "/start-actors.log");
  ASSERT_EQ(run({"/bin/bash", deploy + "start-evaluator.sh", "--run-dir", run_dir, "--every-steps", "4000", "--domain-id",
                 domain, "--secure", creds},
                dir + "/start-evaluator.log", script_environment),
            0)
      << text_of(dir + "/start-evaluator.log");
  const auto stop = [&] {
    return run({"/bin/bash", deploy + "stop.sh", "--run-dir", run_dir}, dir + "/stop.log", script_environment);
  };

  const bool trained = listener.wait_for(
      [&] {
        return listener.metric("learner", "0", "steps_ingested") >= 12000 &&
               listener.metric("learner", "0", "critic_updates") > 0 && listener.status_policy_version("actor", "0") > 1 &&
               listener.status_policy_version("actor", "1") > 1;
      },
      180s);
  // A participant without credentials on the same domain hears none of it.
  const auto outsider = probe("outsider", loopback_uri(), {"--domain", domain, "--listen", "status", "--seconds", "4"});
  const auto insider = probe("insider", uri("monitor"), {"--domain", domain, "--listen", "status", "--seconds", "4"});
  const bool evaluated = listener.wait_for([&] { return listener.metric("evaluator", "0", "survival_rate") >= 0; }, 120s);
  const double gaps = listener.metric("learner", "0", "sequence_gaps");
  const double rejected = listener.metric("learner", "0", "rejected_steps");
  EXPECT_EQ(stop(), 0) << text_of(dir + "/stop.log");
  ASSERT_TRUE(trained) << "steps_ingested " << listener.metric("learner", "0", "steps_ingested") << ", critic_updates "
                       << listener.metric("learner", "0", "critic_updates") << ", actor versions "
                       << listener.status_policy_version("actor", "0") << " and "
                       << listener.status_policy_version("actor", "1") << "; learner log:\n"
                       << text_of(run_dir + "/logs/learner.log") << "\nactor log:\n"
                       << text_of(run_dir + "/logs/actor-0.log");
  EXPECT_TRUE(evaluated) << "no evaluation published; evaluator log:\n" << text_of(run_dir + "/logs/evaluator.log");
  EXPECT_EQ(gaps, 0) << "sequence gaps in the secured transitions";
  EXPECT_EQ(rejected, 0) << "steps rejected by the learner";
  EXPECT_EQ(outsider.value("samples", -1), 0) << "a participant without credentials heard the run: " << outsider.dump();
  EXPECT_EQ(outsider.value("max_matched_writers", -1), 0) << outsider.dump();
  EXPECT_GT(insider.value("samples", 0), 0) << "the control with monitor credentials heard nothing: " << insider.dump();
  // The run's results are the learner's: a policy that verifies, and the checkpoint.
  EXPECT_NO_THROW(policy::load_snapshot(run_dir + "/policy.pb"));
  EXPECT_TRUE(fs::exists(run_dir + "/checkpoint.pb"));
}

// The flight stack's identity (deploy/security/README.md: the follower reads the policy topic and
// publishes its heartbeat and metrics, nothing else), with the real l2f-policy-follower.
TEST_F(Security, FollowerCredentialsFlyThePolicyAndGrantNothingElse) {
  constexpr int kNotAllowed = DDS_RETCODE_NOT_ALLOWED_BY_SECURITY;
  // What the follower's credentials may create: a reader of the policy and the writers of its
  // heartbeat and metrics; not what would let a flight stack steer training (policy, run
  // configuration, transitions), nor read what it has no use for.
  EXPECT_EQ(reader_rc("follower-reads-policy", uri("follower"), "policy"), 0) << "the follower's own input";
  EXPECT_EQ(writer_rc("follower-status", uri("follower"), "status"), 0) << "the follower's heartbeat";
  EXPECT_EQ(writer_rc("follower-metrics", uri("follower"), "metrics"), 0) << "the follower's rejections by reason";
  for (const std::string topic : {"policy", "behaviour_policy", "run_config", "transitions"})
    EXPECT_EQ(writer_rc("follower-writes-" + topic, uri("follower"), topic), kNotAllowed)
        << "a writer on " << topic << " with the follower's credentials";
  for (const std::string topic : {"behaviour_policy", "transitions", "run_config", "status", "metrics"})
    EXPECT_EQ(reader_rc("follower-reads-" + topic, uri("follower"), topic), kNotAllowed)
        << "a reader on " << topic << " with the follower's credentials";

  const std::string dir = root_ + "/follower";
  const std::string secured_run = dir + "/secured", outsider_run = dir + "/outsider";
  fs::create_directories(dir);
  const std::string deploy = std::string(L2F_SOURCE_DIR) + "/deploy/";
  const std::string domain = std::to_string(kFollowerDomain);
  const std::string policy_file = std::string(L2F_TEST_DATA_DIR) + "/follower/precise-seed0.pb";
  const std::string run_id = policy::load_snapshot(policy_file).run_id();
  // The scripts choose the network configuration themselves (loopback.xml) and append the
  // credentials only with --secure.
  const std::vector<std::string> script_environment{"CYCLONEDDS_URI", "L2F_SECURE", std::string("L2F_BIN=") + L2F_BIN_DIR};
  // Bounded flights: a follower left behind by a failed assertion ends by itself.
  const auto start = [&](const std::string& run_dir, const std::string& id, std::vector<std::string> extra) {
    std::vector<std::string> argv{"/bin/bash", deploy + "start-follower.sh", "--run-dir", run_dir, "--id", id,
                                  "--domain-id", domain, "--duration-s", "120"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return run(argv, dir + "/start-follower-" + id + ".log", script_environment);
  };
  const auto stop = [&](const std::string& run_dir, const std::string& log) {
    return run({"/bin/bash", deploy + "stop.sh", "--run-dir", run_dir}, log, script_environment);
  };
  const std::string secured_log = secured_run + "/logs/follower-0.log", outsider_log = outsider_run + "/logs/follower-1.log";

  // This process listens as the deployment's monitor.
  ::setenv("CYCLONEDDS_URI", uri("monitor").c_str(), 1);
  test::DdsListener listener(kFollowerDomain);
  ASSERT_EQ(start(secured_run, "0", {"--pin-run", run_id, "--secure", root_ + "/creds"}), 0)
      << text_of(dir + "/start-follower-0.log");
  ASSERT_EQ(start(outsider_run, "1", {"--pin-run", run_id}), 0) << text_of(dir + "/start-follower-1.log");
  // Both are on the domain before the policy is published: the secured one's heartbeat reaches
  // the monitor's credentials, the outsider says so in its log (no secured reader hears it).
  const bool secured_up =
      listener.wait_for([&] { return listener.status_state("follower", "0") == "waiting_for_policy"; }, 30s);
  const bool outsider_up =
      listener.wait_for([&] { return text_of(outsider_log).find("following rt/l2f/policy") != std::string::npos; }, 30s);
  EXPECT_TRUE(secured_up) << "no heartbeat 'waiting_for_policy' of the secured follower (state '"
                          << listener.status_state("follower", "0") << "'); its log:\n" << text_of(secured_log);
  EXPECT_TRUE(outsider_up) << "the follower without credentials never started; its log:\n" << text_of(outsider_log);

  // The learner's credentials publish a valid snapshot (the precise.textproto seed-0 policy).
  const auto published = probe("follower-learner", uri("learner"),
                               {"--domain", domain, "--write-policy", policy_file, "--policy-version",
                                std::to_string(kFollowedVersion), "--seconds", "4"});
  const bool flies = listener.wait_for(
      [&] { return listener.status_policy_version("follower", "0") == kFollowedVersion; }, 20s);
  const bool accepted =
      listener.wait_for([&] { return listener.metric("follower", "0", "policies_accepted", 0) >= 1; }, 10s);
  const std::string flying_state = listener.status_state("follower", "0");
  const std::uint64_t flying_version = listener.status_policy_version("follower", "0");
  // The outsider ran through the whole publication and after it (the writer kept the sample for
  // late joiners while it lived).
  const std::string outsider_heard = listener.status_state("follower", "1");
  EXPECT_EQ(stop(secured_run, dir + "/stop-0.log"), 0) << text_of(dir + "/stop-0.log");
  EXPECT_EQ(stop(outsider_run, dir + "/stop-1.log"), 0) << text_of(dir + "/stop-1.log");
  const std::string secured = text_of(secured_log), outsider = text_of(outsider_log);

  // (a) The secured follower flies the published version: its heartbeat, its metrics, its output.
  EXPECT_TRUE(flies) << "heartbeat policy version of the secured follower: " << flying_version << ", published "
                     << kFollowedVersion << "; its log:\n" << secured;
  EXPECT_EQ(flying_state, "flying run " + run_id) << "the secured follower's heartbeat state";
  EXPECT_TRUE(accepted) << "policies_accepted in the follower's metrics: "
                        << listener.metric("follower", "0", "policies_accepted");
  const std::string flying_line = "flying policy version " + std::to_string(kFollowedVersion) + " of run " + run_id;
  EXPECT_NE(secured.find(flying_line), std::string::npos) << "'" << flying_line << "' in the follower's log:\n" << secured;
  EXPECT_NE(secured.find("final policy version " + std::to_string(kFollowedVersion)), std::string::npos) << secured;
  // Matched readers: the secured follower's and this listener's, not the outsider's.
  EXPECT_EQ(published.value("max_matched_readers", -1), 2)
      << "readers the learner's policy writer matched (secured follower + monitor listener): " << published.dump();

  // (c) The follower without credentials never received it, and no secured reader heard it.
  EXPECT_EQ(outsider.find("flying policy version"), std::string::npos) << "the outsider flew a policy:\n" << outsider;
  EXPECT_NE(outsider.find("flew 0 ticks with a policy"), std::string::npos) << outsider;
  EXPECT_EQ(outsider_heard, "") << "the monitor's credentials heard the outsider's heartbeat";
}

TEST_F(Security, StartScriptsRefuseAFolderWithoutTheRolesCredentials) {
  const std::string deploy = std::string(L2F_SOURCE_DIR) + "/deploy/";
  const fs::path partial = root_ + "/partial";
  fs::remove_all(partial);
  fs::create_directories(partial);
  fs::copy(root_ + "/creds/actor", partial / "actor");
  const std::vector<std::string> environment{"L2F_SECURE", std::string("L2F_BIN=") + L2F_BIN_DIR};
  for (const std::string script : {"start-learner.sh", "start-evaluator.sh", "start-follower.sh"}) {
    const fs::path log = partial / (script + ".log");
    EXPECT_EQ(run({"/bin/bash", deploy + script, "--run-dir", (partial / "run").string(), "--secure", partial.string()},
                  log, environment),
              2)
        << text_of(log);
    EXPECT_NE(text_of(log).find("make-credentials.sh"), std::string::npos) << text_of(log);
  }
  const fs::path missing_log = partial / "missing.log";
  EXPECT_EQ(run({"/bin/bash", deploy + "start-actors.sh", "--run-dir", (partial / "run").string(), "--secure",
                 root_ + "/no-such-folder"},
                missing_log, environment),
            2)
      << text_of(missing_log);
  EXPECT_FALSE(fs::exists(partial / "run" / "pids")) << "a process was started without its credentials";
}

}  // namespace
}  // namespace l2f
