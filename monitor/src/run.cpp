// l2f-monitor's loop (monitor/include/l2f/monitor/run.hpp).
#include "l2f/monitor/run.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <optional>

#include "l2f/file_io.hpp"
#include "l2f/learner/progress.hpp"
#include "l2f/monitor/recorder.hpp"
#include "l2f/monitor/table.hpp"

namespace l2f::monitor {
namespace {

// The snapshot's and the lost records' time_s stand beside the senders' own (Heartbeat::time_s)
// in the same streams and files, so the loop keeps wall time too [s since the Unix epoch].
double wall_time_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

int run(const MonitorOptions& options, MonitorFeed& feed, const std::atomic<bool>& stop, const MonitorOutput& output) {
  std::ostream& out = output.text;
  ProcessTable table(options.heartbeats_missed_for_lost);
  std::optional<RunRecorder> recorder;
  if (!options.record_dir.empty()) recorder.emplace(options.record_dir);
  const bool stream_json = options.json && !options.once;
  const bool show_table = !options.json && !options.once && !options.progress;
  const bool terminal = !options.plain && output.terminal;
  learner::ProgressPrinter progress_printer(output.progress, options.progress && terminal, options.plain_interval_s);
  if (options.progress) progress_printer.update(service_progress(table), 0, true);
  const double started = wall_time_s();
  double next_render = started + options.period_s;
  std::uint64_t rejected = 0;
  FeedSamples samples;
  while (!stop) {
    feed.wait(std::chrono::milliseconds(100));
    const double now = wall_time_s();
    feed.take(samples);
    rejected += samples.rejected;
    for (const auto& heartbeat : samples.heartbeats) {
      table.on_heartbeat(heartbeat, now);
      if (recorder) recorder->on_heartbeat(heartbeat);
      if (stream_json) out << to_json(heartbeat).dump() << "\n";
    }
    for (const auto& metrics : samples.metrics) {
      table.on_metrics(metrics, now);
      if (recorder) recorder->on_metrics(metrics, table);
      if (stream_json) out << to_json(metrics).dump() << "\n";
    }
    for (const auto& row : table.refresh(now)) {
      if (recorder) recorder->on_lost(row, now);
      if (stream_json) {
        out << lost_json(row, now).dump() << "\n";
      } else if (!options.once) {
        spdlog::warn("{} {} is lost: no heartbeat for {:.1f} s", row.role, row.id, now - row.last_heartbeat_s);
      }
    }
    if (options.json) out.flush();
    if (options.once && now - started >= options.once_wait_s) {
      out << (options.json ? table.to_json(now).dump() + "\n" : table.render(now)) << std::flush;
      return 0;
    }
    if (now < next_render) continue;
    next_render = now + options.period_s;
    const std::string rendered =
        table.render(now) + (rejected ? std::to_string(rejected) + " malformed samples rejected\n" : std::string());
    if (!options.table_file.empty()) write_file_atomically(options.table_file, rendered, false);
    if (options.progress) progress_printer.update(service_progress(table), now);
    if (show_table) {
      if (terminal) out << "\033[H\033[2J";
      out << rendered << (terminal ? "" : "\n") << std::flush;
    }
  }
  // Stopped: the last state, however short the run (plain output's interval included).
  const double now = wall_time_s();
  if (!options.table_file.empty()) write_file_atomically(options.table_file, table.render(now), false);
  if (options.progress) progress_printer.update(service_progress(table), now, true);
  return 0;
}

}  // namespace l2f::monitor
