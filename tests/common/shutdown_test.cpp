// SIGTERM reaches the program as a request, in ordinary thread context.
#include "l2f/shutdown.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace l2f {
namespace {

bool wait_until(const std::function<bool()>& condition) {
  for (int i = 0; i < 2000 && !condition(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return condition();
}

TEST(ShutdownSignal, SigtermSetsTheFlagAndRunsCallbacksOnce) {
  ShutdownSignal shutdown;
  std::atomic<int> calls{0};
  shutdown.on_request([&] { ++calls; });
  EXPECT_FALSE(shutdown.requested());
  ::kill(::getpid(), SIGTERM);
  ASSERT_TRUE(wait_until([&] { return shutdown.requested(); })) << "SIGTERM not seen within 2 s";
  EXPECT_EQ(shutdown.signal_number(), SIGTERM);
  ::kill(::getpid(), SIGINT);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(calls.load(), 1) << "callbacks must run exactly once";
  // A callback registered after the request runs at once.
  bool late = false;
  shutdown.on_request([&] { late = true; });
  EXPECT_TRUE(late);
}

TEST(ShutdownSignal, ProgrammaticRequest) {
  ShutdownSignal shutdown;
  shutdown.request();
  EXPECT_TRUE(shutdown.requested());
  EXPECT_EQ(shutdown.signal_number(), 0);
}

}  // namespace
}  // namespace l2f
