// The monitor's DDS feed: heartbeats and metrics written on the status and metrics topics arrive
// as Heartbeat and MetricsSample with every field, malformed samples are counted and dropped,
// and interrupt() ends a wait at once. DDS domain 154.
#include "l2f/monitor/dds_feed.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/topics.hpp"

namespace l2f::monitor {
namespace {

using namespace std::chrono_literals;

constexpr std::uint32_t kDomain = 154;

TEST(DdsFeed, HeartbeatsAndMetricsArriveWithEveryFieldAndMalformedOnesAreCounted) {
  const auto feed = open_dds_feed(kDomain);
  const dds::Participant participant(kDomain);
  const auto status_topic = idl::status_topic(participant);
  const auto metrics_topic = idl::metrics_topic(participant);
  const dds::Writer status_writer(participant, status_topic, idl::status_qos());
  const dds::Writer metrics_writer(participant, metrics_topic, idl::metrics_qos());
  ASSERT_TRUE(status_writer.wait_for_readers(1, 10s));
  ASSERT_TRUE(metrics_writer.wait_for_readers(1, 10s));

  idl::Status status;
  status.role = "actor";
  status.id = "7";
  status.state = "running";
  status.policy_version = 5;
  status.step = 1234;
  status.time_s = 1.7e9 + 0.25;
  status.heartbeat_period_s = 0.5;
  status.process_id = 4321;
  status.host = "hostB";
  dds::OwnedSample<l2f_wire_Status> status_sample(l2f_wire_Status_desc);
  idl::to_wire(status, *status_sample);
  status_writer.write(status_sample.get());
  idl::Status nameless = status;
  nameless.role = "";
  dds::OwnedSample<l2f_wire_Status> nameless_sample(l2f_wire_Status_desc);
  idl::to_wire(nameless, *nameless_sample);
  status_writer.write(nameless_sample.get());

  idl::Metrics metrics;
  metrics.source_role = "actor";
  metrics.source_id = "7";
  metrics.time_s = 1.7e9 + 0.5;
  metrics.training_step = 1200;
  metrics.values = {{"steps_per_s", 99.0}, {"mean_episode_steps", std::nan("")}, {"steps_per_s", 98.0}};
  dds::OwnedSample<l2f_wire_Metrics> metrics_sample(l2f_wire_Metrics_desc);
  idl::to_wire(metrics, *metrics_sample);
  metrics_writer.write(metrics_sample.get());

  std::vector<Heartbeat> heartbeats;
  std::vector<MetricsSample> received;
  std::uint64_t rejected = 0;
  FeedSamples samples;
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while ((heartbeats.empty() || received.empty() || rejected == 0) && std::chrono::steady_clock::now() < deadline) {
    feed->wait(100ms);
    feed->take(samples);
    heartbeats.insert(heartbeats.end(), samples.heartbeats.begin(), samples.heartbeats.end());
    received.insert(received.end(), samples.metrics.begin(), samples.metrics.end());
    rejected += samples.rejected;
  }
  ASSERT_EQ(heartbeats.size(), 1u) << "the nameless heartbeat must not pass";
  EXPECT_EQ(rejected, 1u);
  const Heartbeat& h = heartbeats[0];
  EXPECT_EQ(h.role, "actor");
  EXPECT_EQ(h.id, "7");
  EXPECT_EQ(h.state, "running");
  EXPECT_EQ(h.policy_version, 5u);
  EXPECT_EQ(h.step, 1234u);
  EXPECT_DOUBLE_EQ(h.time_s, 1.7e9 + 0.25);
  EXPECT_DOUBLE_EQ(h.heartbeat_period_s, 0.5);
  EXPECT_EQ(h.process_id, 4321u);
  EXPECT_EQ(h.host, "hostB");

  ASSERT_EQ(received.size(), 1u);
  const MetricsSample& m = received[0];
  EXPECT_EQ(m.source_role, "actor");
  EXPECT_EQ(m.source_id, "7");
  EXPECT_DOUBLE_EQ(m.time_s, 1.7e9 + 0.5);
  EXPECT_EQ(m.training_step, 1200u);
  ASSERT_EQ(m.values.size(), 3u) << "values keep their order and repetitions";
  EXPECT_EQ(m.values[0].first, "steps_per_s");
  EXPECT_DOUBLE_EQ(m.values[0].second, 99.0);
  EXPECT_TRUE(std::isnan(m.values[1].second));
  EXPECT_DOUBLE_EQ(m.values[2].second, 98.0);

  feed->take(samples);
  EXPECT_TRUE(samples.heartbeats.empty() && samples.metrics.empty() && samples.rejected == 0)
      << "a take replaces what the previous one returned";
}

TEST(DdsFeed, InterruptEndsAWaitAtOnce) {
  const auto feed = open_dds_feed(kDomain);
  const auto started = std::chrono::steady_clock::now();
  std::thread interrupter([&] {
    std::this_thread::sleep_for(100ms);
    feed->interrupt();
  });
  feed->wait(30s);
  interrupter.join();
  EXPECT_LT(std::chrono::steady_clock::now() - started, 10s);
  const auto again = std::chrono::steady_clock::now();
  feed->wait(30s);
  EXPECT_LT(std::chrono::steady_clock::now() - again, 10s) << "an interrupted feed stays interrupted";
}

}  // namespace
}  // namespace l2f::monitor
