// deploy/cyclonedds/multihost.xml between two "hosts": network namespaces this test creates and
// joins by a veth pair, each process bound to its namespace's veth interface (L2F_DDS_INTERFACE)
// with the other namespace's address as its peer (L2F_DDS_PEER). The learner and a monitor run
// in one, an actor (and later an evaluator) in the other. The test takes the link down:
//   - for 6 s, within the participant lease (10 s): nothing reaches the learner meanwhile, the
//     actor holds its unacknowledged batches (blocked), and afterwards the run continues with
//     no sequence gap;
//   - a late-joining evaluator in the actor's namespace gets the current policy;
//   - for 14 s, beyond the lease: the learner and the actor lose each other, batches written
//     meanwhile are lost, and every lost step is accounted for by a counted sequence gap.
// At the end the actor's simulated steps equal the learner's ingested plus rejected steps plus
// the steps of the counted gaps: no silent loss. Skipped where network namespaces cannot be
// created (no CAP_SYS_ADMIN); the namespaces are deleted however the test ends. All traffic
// stays inside the two namespaces and stops with the processes.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/child_process.hpp"
#include "../support/file_bytes.hpp"

namespace l2f {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string text_of(const fs::path& path) { return test::read_bytes(path.string()); }

// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 213;
constexpr const char* kLearnerAddress = "10.213.0.1";
constexpr const char* kActorAddress = "10.213.0.2";
constexpr const char* kNamespacePrefix = "l2f-partition-";
// The participant lease of multihost.xml (Cyclone's default): a cut shorter than this is
// bridged by the reliable protocol, a longer one loses the peer.
constexpr auto kLease = 10s;
// tests/data/configs/small.textproto's service.transitions_per_batch.
constexpr double kStepsPerBatch = 32;

// Runs `ip ARGS...` to its end; returns the exit code and leaves its output in `output`.
int ip(const std::vector<std::string>& args, std::string* output = nullptr) {
  std::vector<std::string> argv{"/usr/sbin/ip"};
  argv.insert(argv.end(), args.begin(), args.end());
  const fs::path log = fs::temp_directory_path() / ("l2f-partition-ip-" + std::to_string(::getpid()) + ".log");
  test::ChildProcess child(argv, log.string());
  const auto code = child.wait(20s);
  if (output) *output = text_of(log);
  fs::remove(log);
  return code.value_or(-1);
}

// Two namespaces joined by a veth pair, deleted (with the pair) by the destructor: whatever the
// test's outcome, nothing is left behind. Namespaces of earlier runs whose process is gone (a
// killed test) are deleted first.
class NamespacePair {
 public:
  NamespacePair() {
    const std::string self = std::to_string(::getpid());
    learner_ = kNamespacePrefix + self + "-learner";
    actor_ = kNamespacePrefix + self + "-actor";
    learner_interface_ = "l2fl" + std::to_string(::getpid() % 100000);
    actor_interface_ = "l2fa" + std::to_string(::getpid() % 100000);
    remove_stale();
    std::string output;
    if (ip({"netns", "add", learner_}, &output) != 0) {
      error_ = "ip netns add failed: " + output;
      return;
    }
    created_.push_back(learner_);
    if (ip({"netns", "add", actor_}, &output) != 0) {
      error_ = "ip netns add failed: " + output;
      return;
    }
    created_.push_back(actor_);
    const std::vector<std::vector<std::string>> setup{
        {"-n", learner_, "link", "add", learner_interface_, "type", "veth", "peer", "name", actor_interface_, "netns", actor_},
        {"-n", learner_, "addr", "add", std::string(kLearnerAddress) + "/24", "dev", learner_interface_},
        {"-n", actor_, "addr", "add", std::string(kActorAddress) + "/24", "dev", actor_interface_},
        {"-n", learner_, "link", "set", learner_interface_, "up"},
        {"-n", actor_, "link", "set", actor_interface_, "up"},
        {"-n", learner_, "link", "set", "lo", "up"},
        {"-n", actor_, "link", "set", "lo", "up"}};
    for (const auto& command : setup) {
      if (ip(command, &output) != 0) {
        error_ = "ip " + command[2] + " " + command[3] + " failed: " + output;
        return;
      }
    }
  }
  ~NamespacePair() {
    for (const auto& name : created_) ip({"netns", "del", name});
  }
  NamespacePair(const NamespacePair&) = delete;
  NamespacePair& operator=(const NamespacePair&) = delete;

  // Empty when both namespaces and the link are up.
  const std::string& error() const { return error_; }
  bool permitted() const { return !created_.empty(); }
  // Takes the actor's end of the link down or up (the other end loses its carrier with it).
  void set_link(bool up) const {
    ASSERT_EQ(ip({"-n", actor_, "link", "set", actor_interface_, up ? "up" : "down"}), 0);
  }

  // argv for `program args...` in namespace `ns`, bound to its veth and peering with the other.
  std::vector<std::string> in(bool learner_side, std::vector<std::string> argv) const {
    argv.insert(argv.begin(), {"/usr/sbin/ip", "netns", "exec", learner_side ? learner_ : actor_});
    return argv;
  }
  std::vector<std::string> environment(bool learner_side) const {
    return {"CYCLONEDDS_URI=file://" + std::string(L2F_SOURCE_DIR) + "/deploy/cyclonedds/multihost.xml",
            "L2F_DDS_INTERFACE=" + (learner_side ? learner_interface_ : actor_interface_),
            std::string("L2F_DDS_PEER=") + (learner_side ? kActorAddress : kLearnerAddress)};
  }

 private:
  static void remove_stale() {
    std::string list;
    if (ip({"netns", "list"}, &list) != 0) return;
    const std::regex ours(std::string("^") + kNamespacePrefix + "([0-9]+)-(learner|actor)");
    std::istringstream lines(list);
    for (std::string line; std::getline(lines, line);) {
      std::smatch match;
      if (!std::regex_search(line, match, ours)) continue;
      const pid_t owner = static_cast<pid_t>(std::stol(match[1]));
      if (owner != ::getpid() && ::kill(owner, 0) != 0) ip({"netns", "del", match[0].str()});
    }
  }

  std::string learner_, actor_, learner_interface_, actor_interface_, error_;
  std::vector<std::string> created_;
};

// What `l2f-monitor --json` wrote so far: the latest metrics and status of each process.
class MonitorLog {
 public:
  explicit MonitorLog(fs::path path) : path_(std::move(path)) {}

  double metric(const std::string& role, const std::string& name, double missing = -1) {
    refresh();
    const auto it = metrics_[role].find(name);
    return it == metrics_[role].end() ? missing : it->second;
  }
  double status_policy_version(const std::string& role) {
    refresh();
    return status_version_.count(role) ? status_version_[role] : -1;
  }
  // Every metric of `role` whose name contains `part`, as "name=value" (for failure messages).
  std::string metrics_containing(const std::string& role, const std::string& part) {
    refresh();
    std::string out;
    for (const auto& [name, value] : metrics_[role])
      if (name.find(part) != std::string::npos) out += " " + name + "=" + std::to_string(value);
    return out;
  }
  int lost_reports(const std::string& role) {
    refresh();
    return lost_[role];
  }
  bool wait_for(const std::function<bool()>& condition, std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!condition()) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(100ms);
    }
    return true;
  }

 private:
  // Keyed by "role/id" of the sender.
  void refresh() {
    std::ifstream in(path_);
    in.seekg(static_cast<std::streamoff>(offset_));
    for (std::string line; std::getline(in, line);) {
      if (in.eof()) break;  // a line still being written
      offset_ += line.size() + 1;
      const auto j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded() || !j.contains("topic")) continue;
      const std::string key = j.value("role", "") + "/" + j.value("id", "");
      const std::string topic = j["topic"];
      if (topic == "metrics") {
        for (const auto& [name, value] : j["values"].items())
          if (value.is_number()) metrics_[key][name] = value.get<double>();
      } else if (topic == "status") {
        status_version_[key] = j.value("policy_version", 0.0);
      } else if (topic == "lost") {
        ++lost_[key];
      }
    }
  }

  fs::path path_;
  std::size_t offset_ = 0;
  std::map<std::string, std::map<std::string, double>> metrics_;
  std::map<std::string, double> status_version_;
  std::map<std::string, int> lost_;
};

// "stopped after N steps (B batches sent, U steps not sent)" from the actor's log.
struct ActorTotals {
  double simulated_steps, batches_sent, unsent_steps;
};
std::optional<ActorTotals> actor_totals(const std::string& log) {
  std::smatch match;
  if (!std::regex_search(log, match,
                         std::regex(R"(stopped after ([0-9]+) steps \(([0-9]+) batches sent, ([0-9]+) steps not sent\))")))
    return {};
  return ActorTotals{std::stod(match[1]), std::stod(match[2]), std::stod(match[3])};
}

TEST(MultihostPartition, CutLinkLosesNothingSilentlyAndALateEvaluatorGetsThePolicy) {
  NamespacePair hosts;
  if (!hosts.permitted())
    GTEST_SKIP() << "network namespaces are not permitted here (needs root or CAP_SYS_ADMIN): " << hosts.error();
  ASSERT_TRUE(hosts.error().empty()) << hosts.error();

  const std::string dir = test::scratch_directory("l2f-partition-test");
  const std::string run_dir = dir + "/run";
  const std::string config = std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto";
  const std::string domain = std::to_string(kDomain);
  // A step target far above what the test needs (about 100,000 steps) but reached in minutes:
  // should this process be killed before it stops them, the learner finishes and its actors
  // stop with it.
  test::ChildProcess learner(hosts.in(true, {test::binary("l2f-learner"), "--config", config, "--run-dir", run_dir,
                                             "--steps", "3000000", "--domain-id", domain, "--workers", "1"}),
                             dir + "/learner.log", hosts.environment(true));
  test::ChildProcess monitor(hosts.in(true, {test::binary("l2f-monitor"), "--json", "--domain-id", domain}),
                             dir + "/monitor.jsonl", hosts.environment(true));
  test::ChildProcess actor(hosts.in(false, {test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "1",
                                            "--domain-id", domain}),
                           dir + "/actor.log", hosts.environment(false));
  MonitorLog seen(dir + "/monitor.jsonl");
  const auto logs = [&] { return "\nlearner log:\n" + learner.log() + "\nactor log:\n" + actor.log(); };

  // Across the link: transitions one way, the policy the other.
  ASSERT_TRUE(seen.wait_for([&] { return seen.metric("learner/0", "steps_ingested") >= 8000; }, 120s))
      << "the learner did not ingest 8000 steps from the other namespace" << logs();
  ASSERT_TRUE(seen.wait_for([&] { return seen.status_policy_version("actor/0") >= 1; }, 60s))
      << "the actor never reported a policy" << logs();

  // 1. A cut within the lease.
  const double blocked_before = seen.metric("actor/0", "blocked_s");
  const int lost_before = seen.lost_reports("actor/0");
  hosts.set_link(false);
  std::this_thread::sleep_for(6s);
  const double ingested_after_cut = seen.metric("learner/0", "steps_ingested");
  hosts.set_link(true);
  // The cut was real: the monitor beside the learner stopped hearing the actor's heartbeats.
  EXPECT_GT(seen.lost_reports("actor/0"), lost_before) << "the monitor heard the actor through the cut";
  ASSERT_TRUE(seen.wait_for([&] { return seen.metric("learner/0", "steps_ingested") >= ingested_after_cut + 4000; }, 60s))
      << "the run did not continue after the link came back" << logs();
  EXPECT_GE(seen.metric("actor/0", "blocked_s") - blocked_before, 3.0)
      << "the actor did not hold its batches while the link was down";
  EXPECT_EQ(seen.metric("learner/0", "sequence_gaps"), 0) << "batches lost across a cut within the lease";

  // 2. A late evaluator on the actor's side gets the current policy at once.
  const double current = seen.metric("learner/0", "policy_version");
  ASSERT_GT(current, 0);
  test::ChildProcess evaluator(hosts.in(false, {test::binary("l2f-evaluator"), "follow", "--run-dir", run_dir,
                                                "--every-steps", "1000000", "--episodes", "4", "--domain-id", domain}),
                               dir + "/evaluator.log", hosts.environment(false));
  EXPECT_TRUE(seen.wait_for([&] { return seen.status_policy_version("evaluator/0") >= current; }, 60s))
      << "the late evaluator reports version " << seen.status_policy_version("evaluator/0") << ", current " << current
      << "; its log:\n" << evaluator.log();

  // 3. A cut beyond the lease: the peers lose each other; what the actor wrote into the void is
  // gone, and must show up as counted gaps.
  const int lost_before_long_cut = seen.lost_reports("actor/0");
  hosts.set_link(false);
  std::this_thread::sleep_for(kLease + 4s);
  const double ingested_before_return = seen.metric("learner/0", "steps_ingested");
  hosts.set_link(true);
  EXPECT_GT(seen.lost_reports("actor/0"), lost_before_long_cut) << "the monitor heard the actor through the long cut";
  ASSERT_TRUE(seen.wait_for([&] { return seen.metric("learner/0", "steps_ingested") >= ingested_before_return + 4000; },
                            90s))
      << "the run did not continue after a cut beyond the lease" << logs();

  // The actor stops (its last batch flushed); the learner's accounting must cover every step.
  actor.signal(SIGTERM);
  const auto actor_code = actor.wait(30s);
  ASSERT_TRUE(actor_code.has_value()) << "the actor did not stop" << logs();
  EXPECT_EQ(*actor_code, 0) << logs();
  const auto totals = actor_totals(actor.log());
  ASSERT_TRUE(totals.has_value()) << "no totals in the actor's log" << logs();
  // Plain variables, not structured bindings: lambdas below capture them (clang 14 forbids that).
  const double simulated_steps = totals->simulated_steps, batches_sent = totals->batches_sent,
               unsent_steps = totals->unsent_steps;
  EXPECT_EQ(unsent_steps, 0) << "the actor could not write its last batch when it stopped" << logs();
  // The learner has seen the last batch when its stream reaches the actor's count.
  ASSERT_TRUE(seen.wait_for([&] { return seen.metric("learner/0", "batches_from_actor_0") >= batches_sent; }, 30s))
      << "the learner's stream of actor 0 ends at " << seen.metric("learner/0", "batches_from_actor_0") << " of "
      << batches_sent << " batches sent; the learner's counts:" << seen.metrics_containing("learner/0", "rejected")
      << seen.metrics_containing("learner/0", "actor_") << seen.metrics_containing("learner/0", "seq") << logs();
  std::this_thread::sleep_for(1s);  // one more metrics period: the last batch's steps counted
  const double ingested = seen.metric("learner/0", "steps_ingested");
  const double rejected = seen.metric("learner/0", "rejected_steps", 0);
  const double gaps = seen.metric("learner/0", "sequence_gaps");
  const double lost_steps = simulated_steps - ingested - rejected;
  std::printf("partition: %.0f steps simulated, %.0f ingested, %.0f rejected, %.0f lost in %.0f counted gap batches\n",
              simulated_steps, ingested, rejected, lost_steps, gaps);
  EXPECT_EQ(seen.metric("learner/0", "batches_from_actor_0"), batches_sent);
  EXPECT_GE(lost_steps, gaps) << "every counted gap batch holds at least one step";
  EXPECT_LE(lost_steps, gaps * kStepsPerBatch) << "steps lost beyond the counted gaps (silent loss): " << lost_steps
                                               << " steps, " << gaps << " gap batches of at most " << kStepsPerBatch;
  EXPECT_EQ(learner.running(), true) << "the learner ended" << logs();
  for (auto* child : {&evaluator, &monitor, &learner}) child->signal(SIGTERM);
  EXPECT_TRUE(learner.wait(60s).has_value()) << "the learner did not stop" << logs();
}

}  // namespace
}  // namespace l2f
