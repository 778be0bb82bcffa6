// l2f-monitor: a live table of every l2f process of a domain (status and metrics topics), the
// service's progress line, and the run directory's record of both topics.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <array>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>

#include "l2f/cli.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/idl/reporter.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/learner/monitor.hpp"
#include "l2f/file_io.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-monitor: live table of every l2f process (role, id, state, step, rates, policy version, "
               "last evaluation) from the status and metrics topics"};
  bool once = false, json = false, plain = false, progress = false;
  std::string record_dir, table_file;
  unsigned domain_id = 0;
  double period_s = 1.0, once_wait_s = 3.0, missed = 3.0, plain_interval_s = 10.0;
  app.add_flag("--once", once, "print one snapshot after --once-wait-s and exit");
  app.add_flag("--json", json, "stream one JSON object per received sample (with --once: one snapshot object)");
  app.add_flag("--plain", plain, "print the table without clearing the terminal (for logs)");
  app.add_flag("--progress", progress,
               "print the training progress line instead of the table (rewritten in place on a terminal, a line "
               "every --period-s otherwise): steps, steps/s, elapsed, ETA, policy version, validation survival");
  app.add_option("--record-dir", record_dir,
                 "append every metrics sample to DIR/metrics.jsonl, heartbeats to DIR/status.jsonl and the learner's "
                 "learning curve to DIR/curve.jsonl and DIR/curve.csv");
  app.add_option("--plain-interval-s", plain_interval_s,
                 "--progress when not on a terminal: a line every this many seconds [s]")->check(CLI::PositiveNumber);
  app.add_option("--table-file", table_file, "rewrite the table into this file every --period-s");
  app.add_option("--domain-id", domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  app.add_option("--period-s", period_s, "table refresh period [s]")->check(CLI::PositiveNumber);
  app.add_option("--once-wait-s", once_wait_s, "how long --once collects samples [s]")->check(CLI::PositiveNumber);
  app.add_option("--heartbeats-missed", missed, "heartbeat periods without a heartbeat before a process is lost")
      ->check(CLI::PositiveNumber);
  L2F_CLI_PARSE(app, argc, argv);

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
    std::optional<l2f::learner::RunRecorder> recorder;
    if (!record_dir.empty()) recorder.emplace(record_dir);
    const bool show_table = !json && !once && !progress;
    l2f::learner::ProgressPrinter progress_printer(stdout, progress && !plain && ::isatty(STDOUT_FILENO),
                                                   plain_interval_s);
    if (progress) progress_printer.update(l2f::learner::service_progress(table), 0, true);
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
        if (recorder) recorder->on_status(status);
        if (json && !once) std::cout << l2f::learner::to_json(status).dump() << "\n";
      });
      metrics_reader.take_each<l2f_wire_Metrics>([&](const l2f_wire_Metrics& wire, const dds_sample_info_t&) {
        idl::Metrics metrics;
        if (idl::from_wire(wire, metrics)) {
          ++rejected;
          return;
        }
        table.on_metrics(metrics, now);
        if (recorder) recorder->on_metrics(metrics, table);
        if (json && !once) std::cout << l2f::learner::to_json(metrics).dump() << "\n";
      });
      for (const auto& row : table.refresh(now)) {
        if (recorder) recorder->on_lost(row, now);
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
      if (now < next_render) continue;
      next_render = now + period_s;
      const std::string rendered =
          table.render(now) + (rejected ? std::to_string(rejected) + " malformed samples rejected\n" : std::string());
      if (!table_file.empty()) l2f::write_file_atomically(table_file, rendered, false);
      if (progress) progress_printer.update(l2f::learner::service_progress(table), now);
      if (show_table) {
        if (terminal) std::cout << "\033[H\033[2J";
        std::cout << rendered << (terminal ? "" : "\n") << std::flush;
      }
    }
    // Stopped: the last state, however short the run (plain output's interval included).
    const double now = l2f::idl::wall_time_s();
    if (!table_file.empty()) l2f::write_file_atomically(table_file, table.render(now), false);
    if (progress) progress_printer.update(l2f::learner::service_progress(table), now, true);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
