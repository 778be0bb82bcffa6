// The progress line of a training run, the same for l2f-train and for the service (l2f-monitor
// --progress, what deploy/train.sh shows): steps done / total, steps per second, elapsed time and
// ETA, the policy version and the last validation survival. On a terminal the line is rewritten
// in place; otherwise plain lines, at most one per interval, so that logs stay readable.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

namespace l2f::learner {

struct Progress {
  std::uint64_t step = 0;
  std::uint64_t total_steps = 0;
  // Recent environment steps per second [1/s]; NaN before it is known.
  double steps_per_s = std::nan("");
  // Training wall time so far [s].
  double elapsed_s = 0;
  // NaN: not shown (none yet, or l2f-train, which publishes no versions).
  double policy_version = std::nan("");
  double validation_survival_rate = std::nan("");
  // A state word shown first when not empty ("waiting for the learner", "warmup", ...).
  std::string state;
  // Extra text at the end of the line (e.g. losses).
  std::string extra;
};

// "step 120000/1000000 (12.0%) | 2950 steps/s | elapsed 0:41 | ETA 4:58 | policy 12 |
// validation survival 0.87"; unknown parts read "-".
std::string format_progress(const Progress& progress);
// "0:41", "1:02:03".
std::string format_duration(double seconds);

class ProgressPrinter {
 public:
  // in_place: carriage return and clear-to-end-of-line before each line (a terminal), else a
  // plain line per update, at most one per plain_interval_s.
  ProgressPrinter(std::FILE* out, bool in_place, double plain_interval_s);
  ~ProgressPrinter();
  ProgressPrinter(const ProgressPrinter&) = delete;
  ProgressPrinter& operator=(const ProgressPrinter&) = delete;

  // Shows `progress` (now_s: a monotonic clock [s], for the plain-line interval). force: print
  // a plain line even inside the interval (the last one of a run).
  void update(const Progress& progress, double now_s, bool force = false);
  // Ends an in-place line with a newline so that later output starts on a line of its own.
  void finish();
  bool in_place() const { return in_place_; }

 private:
  std::FILE* out_;
  bool in_place_;
  double plain_interval_s_;
  double last_plain_s_ = -1e300;
  bool line_open_ = false;
};

// True when `stream` is a terminal (isatty).
bool is_terminal(std::FILE* stream);

}  // namespace l2f::learner
