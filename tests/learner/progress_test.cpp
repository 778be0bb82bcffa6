// The progress line of l2f-train and of the service: what it says (steps, rate, elapsed, ETA,
// policy version, validation survival), and how it is printed (in place on a terminal, plain
// lines at most once per interval otherwise).
#include "l2f/learner/progress.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace l2f::learner {
namespace {

TEST(Progress, LineNamesStepsRateElapsedEtaVersionAndSurvival) {
  Progress p;
  p.step = 250'000;
  p.total_steps = 1'000'000;
  p.steps_per_s = 5000;
  p.elapsed_s = 50;
  p.policy_version = 12;
  p.validation_survival_rate = 0.87;
  p.state = "training";
  const std::string line = format_progress(p);
  // 750,000 steps left at 5,000 steps/s: 150 s.
  for (const char* part : {"training | ", "step 250000/1000000 (25.0%)", "5000 steps/s", "elapsed 0:50", "ETA 2:30",
                           "policy 12", "validation survival 0.87"})
    EXPECT_NE(line.find(part), std::string::npos) << "'" << part << "' missing in: " << line;
}

TEST(Progress, UnknownPartsReadDash) {
  Progress p;
  p.state = "waiting for the learner";
  const std::string line = format_progress(p);
  EXPECT_NE(line.find("- steps/s"), std::string::npos) << line;
  EXPECT_NE(line.find("ETA -"), std::string::npos) << line;
  EXPECT_NE(line.find("validation survival -"), std::string::npos) << line;
  EXPECT_EQ(line.find("policy"), std::string::npos) << "no version known, none shown: " << line;
}

TEST(Progress, DurationsInMinutesAndHours) {
  EXPECT_EQ(format_duration(0), "0:00");
  EXPECT_EQ(format_duration(59.6), "1:00");
  EXPECT_EQ(format_duration(3723), "1:02:03");
  EXPECT_EQ(format_duration(-1), "-");
  EXPECT_EQ(format_duration(std::nan("")), "-");
}

std::string printed(bool in_place, double interval_s, const std::vector<std::pair<double, bool>>& updates) {
  char* buffer = nullptr;
  std::size_t size = 0;
  std::FILE* out = open_memstream(&buffer, &size);
  {
    ProgressPrinter printer(out, in_place, interval_s);
    Progress p;
    p.total_steps = 100;
    for (const auto& [now, force] : updates) {
      ++p.step;
      printer.update(p, now, force);
    }
  }
  std::fclose(out);
  std::string text(buffer, size);
  std::free(buffer);
  return text;
}

TEST(ProgressPrinter, InPlaceRewritesOneLineAndEndsIt) {
  const std::string text = printed(true, 10, {{0, false}, {0.1, false}, {0.2, false}});
  EXPECT_EQ(std::count(text.begin(), text.end(), '\r'), 3) << "every update rewrites the line";
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << "one newline, at the end";
  EXPECT_EQ(text.back(), '\n');
  EXPECT_NE(text.find("step 3/100"), std::string::npos) << text;
}

TEST(ProgressPrinter, PlainLinesAtMostOncePerIntervalUnlessForced) {
  const std::string text = printed(false, 10, {{0, false}, {5, false}, {10, false}, {12, false}, {13, true}});
  EXPECT_EQ(text.find('\r'), std::string::npos) << "no carriage return in plain output";
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 3) << text;
  EXPECT_NE(text.find("step 1/100"), std::string::npos);
  EXPECT_NE(text.find("step 3/100"), std::string::npos);
  EXPECT_EQ(text.find("step 2/100"), std::string::npos) << "inside the interval: " << text;
  EXPECT_NE(text.find("step 5/100"), std::string::npos) << "forced: " << text;
}

}  // namespace
}  // namespace l2f::learner
