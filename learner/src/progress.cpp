// The progress line (learner/include/l2f/learner/progress.hpp).
#include "l2f/learner/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <spdlog/fmt/fmt.h>

namespace l2f::learner {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "-";
  const auto total = static_cast<long long>(std::llround(seconds));
  const long long h = total / 3600, m = (total / 60) % 60, s = total % 60;
  return h > 0 ? fmt::format("{}:{:02}:{:02}", h, m, s) : fmt::format("{}:{:02}", m, s);
}

std::string format_progress(const Progress& p) {
  std::string line;
  if (!p.state.empty()) line += p.state + " | ";
  if (p.total_steps > 0) {
    line += fmt::format("step {}/{} ({:.1f}%)", p.step, p.total_steps,
                        100.0 * static_cast<double>(std::min(p.step, p.total_steps)) / static_cast<double>(p.total_steps));
  } else {
    line += fmt::format("step {}", p.step);
  }
  const bool rate_known = std::isfinite(p.steps_per_s) && p.steps_per_s > 0;
  line += rate_known ? fmt::format(" | {:.0f} steps/s", p.steps_per_s) : std::string(" | - steps/s");
  line += " | elapsed " + format_duration(p.elapsed_s);
  const double remaining = p.total_steps > p.step ? static_cast<double>(p.total_steps - p.step) : 0.0;
  line += " | ETA " + (rate_known ? format_duration(remaining / p.steps_per_s) : std::string("-"));
  line += std::isfinite(p.policy_version) ? fmt::format(" | policy {:.0f}", p.policy_version) : std::string();
  line += " | validation survival " +
          (std::isfinite(p.validation_survival_rate) ? fmt::format("{:.2f}", p.validation_survival_rate)
                                                     : std::string("-"));
  if (!p.extra.empty()) line += " | " + p.extra;
  return line;
}

ProgressPrinter::ProgressPrinter(std::FILE* out, bool in_place, double plain_interval_s)
    : out_(out), in_place_(in_place), plain_interval_s_(plain_interval_s) {}

ProgressPrinter::~ProgressPrinter() { finish(); }

void ProgressPrinter::update(const Progress& progress, double now_s, bool force) {
  const std::string line = format_progress(progress);
  if (in_place_) {
    std::fprintf(out_, "\r\033[K%s", line.c_str());
    line_open_ = true;
  } else {
    if (!force && now_s - last_plain_s_ < plain_interval_s_) return;
    last_plain_s_ = now_s;
    std::fprintf(out_, "%s\n", line.c_str());
  }
  std::fflush(out_);
}

void ProgressPrinter::finish() {
  if (line_open_) {
    std::fputc('\n', out_);
    std::fflush(out_);
    line_open_ = false;
  }
}

bool is_terminal(std::FILE* stream) { return ::isatty(::fileno(stream)) == 1; }

}  // namespace l2f::learner
