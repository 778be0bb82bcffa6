// l2f-monitor: a live table of every l2f process of a domain (status and metrics topics).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <array>
#include <chrono>
#include <cstdio>
#include <iostream>

#include "l2f/dds/entity.hpp"
#include "l2f/idl/reporter.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/learner/monitor.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-monitor: live table of every l2f process (role, id, state, step, rates, policy version, "
               "last evaluation) from the status and metrics topics"};
  bool once = false, json = false, plain = false;
  unsigned domain_id = 0;
  double period_s = 1.0, once_wait_s = 3.0, missed = 3.0;
  app.add_flag("--once", once, "print one snapshot after --once-wait-s and exit");
  app.add_flag("--json", json, "stream one JSON object per received sample (with --once: one snapshot object)");
  app.add_flag("--plain", plain, "print the table without clearing the terminal (for logs)");
  app.add_option("--domain-id", domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  app.add_option("--period-s", period_s, "table refresh period [s]")->check(CLI::PositiveNumber);
  app.add_option("--once-wait-s", once_wait_s, "how long --once collects samples [s]")->check(CLI::PositiveNumber);
  app.add_option("--heartbeats-missed", missed, "heartbeat periods without a heartbeat before a process is lost")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  l2f::ShutdownSignal shutdown;
  try {
    l2f::setup_logging("monitor");
    namespace dds = l2f::dds;
    namespace idl = l2f::idl;
    dds::Participant participant(domain_id);
    const auto status_topic = idl::status_topic(participant);
    const auto metrics_topic = idl::metrics_topic(participant);
    const dds::Reader status_reader(participant, status_topic, idl::status_qos());
    const dds::Reader metrics_reader(participant, metrics_topic, idl::metrics_qos());
    const dds::ReadCondition status_ready(status_reader);
    const dds::ReadCondition metrics_ready(metrics_reader);
    const dds::GuardCondition stop(participant);
    const dds::WaitSet waitset(participant);
    waitset.attach(status_ready, 1);
    waitset.attach(metrics_ready, 2);
    waitset.attach(stop, 3);
    shutdown.on_request([&stop] { stop.trigger(); });

    l2f::learner::ProcessTable table(missed);
    const bool terminal = !plain && ::isatty(STDOUT_FILENO);
    const double started = l2f::idl::wall_time_s();
    double next_render = started + period_s;
    std::uint64_t rejected = 0;
    while (!shutdown.requested()) {
      waitset.wait(std::chrono::milliseconds(100));
      const double now = l2f::idl::wall_time_s();
      status_reader.take_each<l2f_wire_Status>([&](const l2f_wire_Status& wire, const dds_sample_info_t&) {
        idl::Status status;
        if (idl::from_wire(wire, status)) {
          ++rejected;
          return;
        }
        table.on_status(status, now);
        if (json && !once) std::cout << l2f::learner::to_json(status).dump() << "\n";
      });
      metrics_reader.take_each<l2f_wire_Metrics>([&](const l2f_wire_Metrics& wire, const dds_sample_info_t&) {
        idl::Metrics metrics;
        if (idl::from_wire(wire, metrics)) {
          ++rejected;
          return;
        }
        table.on_metrics(metrics, now);
        if (json && !once) std::cout << l2f::learner::to_json(metrics).dump() << "\n";
      });
      for (const auto& row : table.refresh(now)) {
        if (json && !once) {
          std::cout << nlohmann::json{{"topic", "lost"}, {"role", row.role}, {"id", row.id}, {"time_s", now}}.dump()
                    << "\n";
        } else if (!once) {
          spdlog::warn("{} {} is lost: no heartbeat for {:.1f} s", row.role, row.id, now - row.last_heartbeat_s);
        }
      }
      if (json) std::cout.flush();
      if (once && now - started >= once_wait_s) {
        std::cout << (json ? table.to_json(now).dump() + "\n" : table.render(now)) << std::flush;
        return 0;
      }
      if (!json && !once && now >= next_render) {
        next_render = now + period_s;
        if (terminal) std::cout << "\033[H\033[2J";
        std::cout << table.render(now);
        if (rejected) std::cout << rejected << " malformed samples rejected\n";
        std::cout << (terminal ? "" : "\n") << std::flush;
      }
    }
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
