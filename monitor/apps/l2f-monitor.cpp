// l2f-monitor: a live table of every l2f process of a domain (status and metrics topics), the
// service's progress line, and the run directory's record of both topics.
#include <CLI/CLI.hpp>
#include <atomic>
#include <iostream>

#include "l2f/cli.hpp"
#include "l2f/learner/progress.hpp"
#include "l2f/log.hpp"
#include "l2f/monitor/dds_feed.hpp"
#include "l2f/monitor/run.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-monitor: live table of every l2f process (role, id, state, step, rates, policy version, "
               "last evaluation) from the status and metrics topics"};
  l2f::monitor::MonitorOptions o;
  unsigned domain_id = 0;
  app.add_flag("--once", o.once, "print one snapshot after --once-wait-s and exit");
  app.add_flag("--json", o.json, "stream one JSON object per received sample (with --once: one snapshot object)");
  app.add_flag("--plain", o.plain, "print the table without clearing the terminal (for logs)");
  app.add_flag("--progress", o.progress,
               "print the training progress line instead of the table (rewritten in place on a terminal, a line "
               "every --period-s otherwise): steps, steps/s, elapsed, ETA, policy version, validation survival");
  app.add_option("--record-dir", o.record_dir,
                 "append every metrics sample to DIR/metrics.jsonl, heartbeats to DIR/status.jsonl and the learner's "
                 "learning curve to DIR/curve.jsonl and DIR/curve.csv");
  app.add_option("--plain-interval-s", o.plain_interval_s,
                 "--progress when not on a terminal: a line every this many seconds [s]")->check(CLI::PositiveNumber);
  app.add_option("--table-file", o.table_file, "rewrite the table into this file every --period-s");
  app.add_option("--domain-id", domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  app.add_option("--period-s", o.period_s, "table refresh period [s]")->check(CLI::PositiveNumber);
  app.add_option("--once-wait-s", o.once_wait_s, "how long --once collects samples [s]")->check(CLI::PositiveNumber);
  app.add_option("--heartbeats-missed", o.heartbeats_missed_for_lost,
                 "heartbeat periods without a heartbeat before a process is lost")->check(CLI::PositiveNumber);
  L2F_CLI_PARSE(app, argc, argv);

  l2f::ShutdownSignal shutdown;
  try {
    l2f::setup_logging("monitor");
    const auto feed = l2f::monitor::open_dds_feed(domain_id);
    std::atomic<bool> stop{false};
    shutdown.on_request([&stop, &feed] {
      stop = true;
      feed->interrupt();
    });
    const int status = l2f::monitor::run(o, *feed, stop, {std::cout, stdout, l2f::learner::is_terminal(stdout)});
    l2f::log_process_resources();
    return status;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
