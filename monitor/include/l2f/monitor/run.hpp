// l2f-monitor's loop over any feed: the live table, the --json stream, the progress line, the
// table file and the run directory's records.
#pragma once

#include <atomic>
#include <cstdio>
#include <ostream>
#include <string>

#include "l2f/monitor/feed.hpp"

namespace l2f::monitor {

struct MonitorOptions {
  // Print one snapshot once `once_wait_s` has passed, then return.
  bool once = false;
  double once_wait_s = 3.0;  // [s]
  // Stream one JSON object per received sample (with `once`: one snapshot object instead).
  bool json = false;
  // Print the table without clearing the terminal (for logs).
  bool plain = false;
  // The progress line instead of the table.
  bool progress = false;
  // --progress when not on a terminal: a line every this many seconds [s].
  double plain_interval_s = 10.0;
  // Not empty: where RunRecorder appends both topics (l2f/monitor/recorder.hpp).
  std::string record_dir;
  // Not empty: rewritten with the table every period and once more when the loop stops.
  std::string table_file;
  double period_s = 1.0;  // table refresh period [s]
  double heartbeats_missed_for_lost = 3.0;
};

// Where the loop writes: `text` gets the table and the JSON, `progress` the progress line;
// `terminal` says whether they reach a terminal (the table is then redrawn in place, and so is
// the progress line unless `plain`).
struct MonitorOutput {
  std::ostream& text;
  std::FILE* progress;
  bool terminal = false;
};

// Takes from `feed` until `stop` turns true (or, with `once`, the snapshot is printed) and
// returns the exit status, 0. Throws std::runtime_error when a record or table file cannot be
// written.
int run(const MonitorOptions& options, MonitorFeed& feed, const std::atomic<bool>& stop, const MonitorOutput& output);

}  // namespace l2f::monitor
