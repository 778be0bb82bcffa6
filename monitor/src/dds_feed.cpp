// The monitor's feed over DDS (l2f/monitor/dds_feed.hpp): the only monitor file that sees DDS
// entities and the generated wire types.
#include "l2f/monitor/dds_feed.hpp"

#include "l2f/dds/entity.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/topics.hpp"

namespace l2f::monitor {
namespace {

Heartbeat from_status(const idl::Status& s) {
  return {s.role, s.id, s.state, s.policy_version, s.step, s.time_s, s.heartbeat_period_s, s.process_id, s.host};
}

MetricsSample from_metrics(idl::Metrics&& m) {
  return {std::move(m.source_role), std::move(m.source_id), m.time_s, m.training_step, std::move(m.values)};
}

class DdsFeed final : public MonitorFeed {
 public:
  explicit DdsFeed(std::uint32_t domain_id)
      : participant_(static_cast<dds_domainid_t>(domain_id)),
        status_topic_(idl::status_topic(participant_)),
        metrics_topic_(idl::metrics_topic(participant_)),
        status_reader_(participant_, status_topic_, idl::status_qos()),
        metrics_reader_(participant_, metrics_topic_, idl::metrics_qos()),
        status_ready_(status_reader_),
        metrics_ready_(metrics_reader_),
        interrupted_(participant_),
        waitset_(participant_) {
    waitset_.attach(status_ready_, 1);
    waitset_.attach(metrics_ready_, 2);
    waitset_.attach(interrupted_, 3);
  }

  void take(FeedSamples& out) override {
    out.heartbeats.clear();
    out.metrics.clear();
    out.rejected = 0;
    status_reader_.take_each<l2f_wire_Status>([&](const l2f_wire_Status& wire, const dds_sample_info_t&) {
      idl::Status status;
      if (idl::from_wire(wire, status)) {
        ++out.rejected;
        return;
      }
      out.heartbeats.push_back(from_status(status));
    });
    metrics_reader_.take_each<l2f_wire_Metrics>([&](const l2f_wire_Metrics& wire, const dds_sample_info_t&) {
      idl::Metrics metrics;
      if (idl::from_wire(wire, metrics)) {
        ++out.rejected;
        return;
      }
      out.metrics.push_back(from_metrics(std::move(metrics)));
    });
  }

  void wait(std::chrono::milliseconds timeout) override { waitset_.wait(timeout); }

  void interrupt() override { interrupted_.trigger(); }

 private:
  dds::Participant participant_;
  dds::Topic status_topic_, metrics_topic_;
  dds::Reader status_reader_, metrics_reader_;
  dds::ReadCondition status_ready_, metrics_ready_;
  dds::GuardCondition interrupted_;
  dds::WaitSet waitset_;
};

}  // namespace

std::unique_ptr<MonitorFeed> open_dds_feed(std::uint32_t domain_id) { return std::make_unique<DdsFeed>(domain_id); }

}  // namespace l2f::monitor
