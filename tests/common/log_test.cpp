// The logging helpers of common/: the resource line every service process logs as it stops (read
// back by bench/service_bar.sh) and the rate limit on warnings about outside input.
#include "l2f/log.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>

#include <chrono>
#include <cstring>
#include <ctime>
#include <memory>
#include <regex>
#include <sstream>
#include <thread>
#include <vector>

namespace {

double process_cpu_clock_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Spins until the process's CPU clock has advanced by `seconds`; returns a value that depends on
// the work so that the loop is not optimised away.
double burn_cpu(double seconds) {
  const double start = process_cpu_clock_s();
  volatile double sink = 0;
  while (process_cpu_clock_s() - start < seconds)
    for (int i = 0; i < 100000; ++i) sink = sink + 1e-9 * i;
  return sink;
}

// The default logger's lines, message only, while an instance lives.
class CapturedLog {
 public:
  CapturedLog() : previous_(spdlog::default_logger()) {
    auto logger = std::make_shared<spdlog::logger>("captured", std::make_shared<spdlog::sinks::ostream_sink_mt>(text_));
    logger->set_pattern("%v");
    spdlog::set_default_logger(logger);
  }
  ~CapturedLog() { spdlog::set_default_logger(previous_); }
  CapturedLog(const CapturedLog&) = delete;
  CapturedLog& operator=(const CapturedLog&) = delete;
  std::string text() const { return text_.str(); }

 private:
  std::ostringstream text_;
  std::shared_ptr<spdlog::logger> previous_;
};

TEST(ProcessResources, CountTheCpuTimeTheProcessClockCounts) {
  const auto before = l2f::process_resources();
  const double clock_before = process_cpu_clock_s();
  burn_cpu(0.3);
  const auto after = l2f::process_resources();
  const double clock_s = process_cpu_clock_s() - clock_before;
  const double counted_s = (after.user_cpu_s + after.system_cpu_s) - (before.user_cpu_s + before.system_cpu_s);
  // getrusage and the process CPU clock count the same time at different resolutions.
  EXPECT_NEAR(counted_s, clock_s, 0.05) << "CPU seconds by getrusage " << counted_s << ", by the clock " << clock_s;
  EXPECT_GT(after.user_cpu_s - before.user_cpu_s, 0.2) << "user CPU s before " << before.user_cpu_s << ", after "
                                                       << after.user_cpu_s;
}

TEST(ProcessResources, MaxResidentGrowsWithTouchedMemory) {
  const auto before = l2f::process_resources();
  constexpr std::size_t kBytes = 256u << 20;
  std::vector<char> block(kBytes);
  std::memset(block.data(), 1, block.size());
  const auto after = l2f::process_resources();
  EXPECT_GE(after.max_resident_mb, before.max_resident_mb + 0.5 * kBytes / 1e6)
      << "max resident MB before " << before.max_resident_mb << ", after touching " << kBytes / 1e6 << " MB "
      << after.max_resident_mb << " (block[kBytes - 1] = " << static_cast<int>(block[kBytes - 1]) << ")";
}

TEST(ProcessResources, LoggedAsOneLineWithItsUnits) {
  std::string logged;
  {
    const CapturedLog log;
    burn_cpu(0.05);
    l2f::log_process_resources();
    logged = log.text();
  }
  const std::regex line(R"(resources: (\d+\.\d\d) s user CPU, (\d+\.\d\d) s system CPU, (\d+\.\d) MB max resident\n)");
  std::smatch match;
  ASSERT_TRUE(std::regex_match(logged, match, line)) << "logged '" << logged << "'";
  EXPECT_GE(std::stod(match[1].str()), 0.05) << "user CPU s in the line " << match[1].str();
  EXPECT_GT(std::stod(match[3].str()), 0.0) << "max resident MB in the line " << match[3].str();
}

TEST(RateLimitedLog, HoldsBackRepeatsOfAKeyWithinThePeriodAndSaysHowMany) {
  const CapturedLog log;
  l2f::RateLimitedLog hourly(std::chrono::hours(1));
  EXPECT_TRUE(hourly.warn("nan", "first nan"));
  EXPECT_FALSE(hourly.warn("nan", "second nan"));
  EXPECT_FALSE(hourly.warn("nan", "third nan"));
  EXPECT_TRUE(hourly.warn("size", "first size")) << "another key is limited on its own";
  l2f::RateLimitedLog immediate(std::chrono::milliseconds(0));
  EXPECT_TRUE(immediate.warn("nan", "a"));
  EXPECT_TRUE(immediate.warn("nan", "b")) << "a zero period holds nothing back";
  // Past the period the key logs again and counts what it held back. A machine that stalls for
  // the whole 30 ms between "x" and "y" logs "y" too; the expected text follows what happened.
  l2f::RateLimitedLog brief(std::chrono::milliseconds(30));
  EXPECT_TRUE(brief.warn("nan", "x"));
  const bool y_logged = brief.warn("nan", "y");
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_TRUE(brief.warn("nan", "z")) << "60 ms after the last line, past the 30 ms period";
  EXPECT_EQ(log.text(), std::string("first nan\nfirst size\na\nb\nx\n") +
                            (y_logged ? "y\nz\n" : "z (1 more of 'nan' since the previous line)\n"));
}

}  // namespace
