// l2f-monitor's loop against an in-process feed: what arrives reaches the table, the --json
// stream, the progress line, the table file and the run directory's records; silent processes
// are reported lost once; --once prints one snapshot after its wait.
#include "l2f/monitor/run.hpp"
#include "../support/scratch_directory.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

namespace l2f::monitor {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// Hands out one scripted FeedSamples per take (nothing once the script is used up) and calls
// `on_take` with the number of takes so far, where a test stops the loop or looks at its files.
class FakeFeed final : public MonitorFeed {
 public:
  explicit FakeFeed(std::vector<FeedSamples> script) : script_(std::move(script)) {}
  void take(FeedSamples& out) override {
    out = takes_ < script_.size() ? script_[takes_] : FeedSamples{};
    ++takes_;
    if (on_take) on_take(takes_);
  }
  // Short waits keep the loop turning quickly; the loop must not depend on how long one lasts.
  void wait(std::chrono::milliseconds timeout) override {
    std::this_thread::sleep_for(std::min<std::chrono::milliseconds>(timeout, 5ms));
  }
  void interrupt() override {}
  std::size_t takes() const { return takes_; }
  std::function<void(std::size_t)> on_take;

 private:
  std::vector<FeedSamples> script_;
  std::size_t takes_ = 0;
};

Heartbeat heartbeat(const std::string& role, const std::string& id, double period_s) {
  Heartbeat h;
  h.role = role;
  h.id = id;
  h.state = "training";
  h.step = 1000;
  h.policy_version = 3;
  h.heartbeat_period_s = period_s;
  h.host = "hostA";
  h.process_id = 4242;
  h.time_s = 1.7e9;
  return h;
}

MetricsSample learner_metrics() {
  MetricsSample m;
  m.source_role = "learner";
  m.source_id = "0";
  m.time_s = 1.7e9;
  m.training_step = 1000;
  m.values = {{"steps_ingested", 1000.0}, {"total_steps", 5000.0}, {"transitions_per_s", 250.0},
              {"wall_s", 4.0},          {"critic_loss", 0.5},    {"actor_loss", std::nan("")}};
  return m;
}

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string contents_of(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class MonitorRun : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::scratch_directory(std::string("l2f_monitor_run_test_") +
                                   ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

// A heartbeat and a metrics sample in: with --once --json one snapshot object holds the row, and
// the run directory holds both samples and the learner's curve record.
TEST_F(MonitorRun, OnceJsonSnapshotAndRecordedSamples) {
  FeedSamples first;
  first.heartbeats = {heartbeat("learner", "0", 10)};
  first.metrics = {learner_metrics()};
  FakeFeed feed({first});
  MonitorOptions options;
  options.once = true;
  options.json = true;
  options.once_wait_s = 0.3;
  options.record_dir = dir_.string();
  std::ostringstream text;
  const std::atomic<bool> stop{false};
  const auto started = std::chrono::steady_clock::now();
  EXPECT_EQ(run(options, feed, stop, {text, stdout, false}), 0);
  EXPECT_GE(std::chrono::steady_clock::now() - started, 300ms) << "--once returned before its wait";

  const std::string out = text.str();
  ASSERT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << "--once --json: one snapshot line, no stream: " << out;
  const auto snapshot = nlohmann::json::parse(out);
  ASSERT_EQ(snapshot["processes"].size(), 1u) << snapshot.dump();
  const auto& row = snapshot["processes"][0];
  EXPECT_EQ(row["role"], "learner");
  EXPECT_EQ(row["id"], "0");
  EXPECT_EQ(row["state"], "training");
  EXPECT_EQ(row["step"], 1000);
  EXPECT_EQ(row["policy_version"], 3);
  EXPECT_EQ(row["host"], "hostA");
  EXPECT_EQ(row["process_id"], 4242);
  EXPECT_DOUBLE_EQ(row["metrics"]["transitions_per_s"].get<double>(), 250.0);
  EXPECT_TRUE(row["metrics"]["actor_loss"].is_null()) << "NaN must become null";
  EXPECT_LT(row["heartbeat_age_s"].get<double>(), 5.0);
  EXPECT_GE(row["heartbeat_age_s"].get<double>(), 0.0);

  const auto status = lines_of(path("status.jsonl"));
  ASSERT_EQ(status.size(), 1u);
  const auto h = nlohmann::json::parse(status[0]);
  EXPECT_EQ(h["topic"], "status");
  EXPECT_EQ(h["role"], "learner");
  EXPECT_EQ(h["step"], 1000);
  EXPECT_DOUBLE_EQ(h["heartbeat_period_s"].get<double>(), 10.0);
  EXPECT_DOUBLE_EQ(h["time_s"].get<double>(), 1.7e9) << "the sender's time, not the monitor's";
  const auto metrics = lines_of(path("metrics.jsonl"));
  ASSERT_EQ(metrics.size(), 1u);
  const auto m = nlohmann::json::parse(metrics[0]);
  EXPECT_EQ(m["topic"], "metrics");
  EXPECT_EQ(m["role"], "learner");
  EXPECT_EQ(m["step"], 1000);
  EXPECT_DOUBLE_EQ(m["values"]["critic_loss"].get<double>(), 0.5);
  const auto curve = lines_of(path("curve.jsonl"));
  ASSERT_EQ(curve.size(), 1u) << "one learner metrics sample, one curve record";
  const auto c = nlohmann::json::parse(curve[0]);
  EXPECT_EQ(c["step"], 1000);
  EXPECT_DOUBLE_EQ(c["transitions_per_s"].get<double>(), 250.0);
  EXPECT_EQ(lines_of(path("curve.csv")).size(), 2u) << "header and one row";
}

// Without --once, --json streams every sample as it arrives, and a process whose heartbeats
// stop is reported lost exactly once, on the stream and in status.jsonl; the table file left at
// the stop shows it lost.
TEST_F(MonitorRun, JsonStreamReportsASilentProcessLostOnce) {
  FeedSamples first;
  first.heartbeats = {heartbeat("actor", "1", 0.02)};
  FeedSamples second;
  second.metrics = {learner_metrics()};
  FakeFeed feed({first, second});
  std::atomic<bool> stop{false};
  const auto started = std::chrono::steady_clock::now();
  feed.on_take = [&](std::size_t) {
    if (std::chrono::steady_clock::now() - started > 500ms) stop = true;
  };
  MonitorOptions options;
  options.json = true;
  options.record_dir = dir_.string();
  options.table_file = path("monitor.txt");
  std::ostringstream text;
  EXPECT_EQ(run(options, feed, stop, {text, stdout, false}), 0);

  std::vector<nlohmann::json> stream;
  std::istringstream in(text.str());
  for (std::string line; std::getline(in, line);) stream.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(stream.size(), 3u) << text.str();
  EXPECT_EQ(stream[0]["topic"], "status");
  EXPECT_EQ(stream[0]["id"], "1");
  EXPECT_EQ(stream[1]["topic"], "metrics");
  EXPECT_EQ(stream[2]["topic"], "lost") << "3 periods of 0.02 s passed long before the stop";
  EXPECT_EQ(stream[2]["role"], "actor");
  EXPECT_EQ(stream[2]["id"], "1");

  const auto status = lines_of(path("status.jsonl"));
  ASSERT_EQ(status.size(), 2u);
  EXPECT_EQ(nlohmann::json::parse(status[1])["topic"], "lost");
  const std::string table = contents_of(path("monitor.txt"));
  EXPECT_NE(table.find("LOST"), std::string::npos) << table;
  EXPECT_NE(table.find("learner"), std::string::npos) << "a metrics sample alone makes a row: " << table;
}

// The plain table: printed every period without clearing the screen (--plain on a terminal),
// rewritten into the table file, with the malformed samples the feed refused counted.
TEST_F(MonitorRun, PlainTableEveryPeriodWithRejectedSamples) {
  FeedSamples first;
  first.heartbeats = {heartbeat("learner", "0", 10)};
  first.rejected = 2;
  FeedSamples second;
  second.rejected = 1;
  FakeFeed feed({first, second});
  std::atomic<bool> stop{false};
  const auto started = std::chrono::steady_clock::now();
  std::string table_seen;
  feed.on_take = [&](std::size_t) {
    if (fs::exists(path("monitor.txt"))) table_seen = contents_of(path("monitor.txt"));
    if (std::chrono::steady_clock::now() - started > 400ms) stop = true;
  };
  MonitorOptions options;
  options.plain = true;
  options.period_s = 0.05;
  options.table_file = path("monitor.txt");
  std::ostringstream text;
  EXPECT_EQ(run(options, feed, stop, {text, stdout, true}), 0);

  const std::string out = text.str();
  EXPECT_EQ(out.find("\033["), std::string::npos) << "--plain never clears the terminal";
  std::size_t tables = 0;
  for (auto at = out.find("role "); at != std::string::npos; at = out.find("role ", at + 1)) ++tables;
  EXPECT_GE(tables, 3u) << "a table every 0.05 s for 0.4 s: " << out;
  EXPECT_NE(out.find("3 malformed samples rejected"), std::string::npos) << "counts add up over takes: " << out;
  EXPECT_NE(table_seen.find("3 malformed samples rejected"), std::string::npos) << table_seen;
  EXPECT_NE(table_seen.find("hostA:4242"), std::string::npos) << table_seen;
}

// --progress: the progress line instead of the table; the first line waits for the learner, the
// last (at the stop) shows its step, target and rate.
TEST_F(MonitorRun, ProgressLineFromTheLearner) {
  FeedSamples first;
  first.heartbeats = {heartbeat("learner", "0", 10)};
  first.metrics = {learner_metrics()};
  FakeFeed feed({first});
  std::atomic<bool> stop{false};
  feed.on_take = [&](std::size_t takes) {
    if (takes >= 5) stop = true;
  };
  MonitorOptions options;
  options.progress = true;
  options.plain_interval_s = 100;
  char* buffer = nullptr;
  std::size_t size = 0;
  std::FILE* progress = open_memstream(&buffer, &size);
  std::ostringstream text;
  EXPECT_EQ(run(options, feed, stop, {text, progress, false}), 0);
  std::fclose(progress);
  const std::string lines(buffer, size);
  std::free(buffer);

  EXPECT_TRUE(text.str().empty()) << "no table with --progress: " << text.str();
  EXPECT_EQ(lines.find('\r'), std::string::npos) << "not a terminal: plain lines";
  EXPECT_EQ(std::count(lines.begin(), lines.end(), '\n'), 2) << "the first and the last line only: " << lines;
  EXPECT_NE(lines.find("waiting for the learner"), std::string::npos) << lines;
  EXPECT_NE(lines.find("step 1000/5000"), std::string::npos) << lines;
  EXPECT_NE(lines.find("250 steps/s"), std::string::npos) << lines;
}

// A stop requested before the loop starts: nothing is taken, and the table file still shows the
// (empty) table.
TEST_F(MonitorRun, StopBeforeTheFirstTakeStillWritesTheTableFile) {
  FeedSamples first;
  first.heartbeats = {heartbeat("learner", "0", 10)};
  FakeFeed feed({first});
  const std::atomic<bool> stop{true};
  MonitorOptions options;
  options.table_file = path("monitor.txt");
  std::ostringstream text;
  EXPECT_EQ(run(options, feed, stop, {text, stdout, false}), 0);
  EXPECT_EQ(feed.takes(), 0u);
  const std::string table = contents_of(path("monitor.txt"));
  EXPECT_EQ(table.rfind("role ", 0), 0u) << table;
  EXPECT_EQ(table.find("learner"), std::string::npos) << table;
}

// A record directory that cannot be written is an error, not a silent loss.
TEST_F(MonitorRun, UnwritableRecordDirectoryThrows) {
  FakeFeed feed({});
  const std::atomic<bool> stop{false};
  MonitorOptions options;
  options.record_dir = path("no/such/dir");
  std::ostringstream text;
  EXPECT_THROW(run(options, feed, stop, {text, stdout, false}), std::runtime_error);
}

}  // namespace
}  // namespace l2f::monitor
