// Swapping without tearing (l2f/follower/follower.hpp): a control thread calls act() while
// another thread keeps swapping between two policies; every output must be exactly one of the
// two policies' outputs. In the ThreadSanitizer suite (L2F_TSAN_TESTS).
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "l2f/follower/follower.hpp"
#include "support.hpp"

namespace l2f::follower {
namespace {

TEST(FollowerSwap, ActNeverSeesHalfAPolicy) {
  const PolicyDescription a = testing::paper_policy(21, 1, "run-s");
  const PolicyDescription b = testing::paper_policy(22, 1, "run-s");
  StateEstimate state;
  state.position_m = {0.1f, -0.05f, 0.2f};
  state.orientation = {0.99f, 0.1f, 0.f, 0.f};
  state.angular_velocity_radps = {0.3f, 0.f, -0.2f};
  // Each policy's output for the state with the initial history.
  auto output_of = [&](const PolicyDescription& p) {
    Follower f;
    EXPECT_FALSE(f.offer(p));
    MotorCommands c;
    EXPECT_TRUE(f.act(state, Reference{}, c));
    return c.action;
  };
  const auto out_a = output_of(a), out_b = output_of(b);
  ASSERT_NE(out_a, out_b) << "the two policies must differ to tell them apart";

  Follower follower;
  ASSERT_FALSE(follower.offer(a));
  std::atomic<bool> stop{false};
  constexpr std::uint64_t kSwaps = 500;
  std::thread swapper([&] {
    PolicyDescription next;
    for (std::uint64_t v = 2; v < 2 + kSwaps; ++v) {
      next = v % 2 == 0 ? b : a;
      next.policy_version = v;
      const auto rejection = follower.offer(next);
      EXPECT_FALSE(rejection) << "version " << v << ": " << (rejection ? rejection->detail : "");
    }
    stop = true;
  });
  std::uint64_t seen_a = 0, seen_b = 0, torn = 0, calls = 0;
  while (!stop.load() || calls < 1000) {
    follower.reset_history();
    MotorCommands c;
    ASSERT_TRUE(follower.act(state, Reference{}, c));
    ++calls;
    if (c.action == out_a)
      ++seen_a;
    else if (c.action == out_b)
      ++seen_b;
    else if (++torn <= 3)
      ADD_FAILURE() << "call " << calls << ": output " << c.action[0] << " " << c.action[1] << " " << c.action[2]
                    << " " << c.action[3] << " is neither policy's (a " << out_a[0] << ", b " << out_b[0] << ")";
  }
  swapper.join();
  EXPECT_EQ(torn, 0u) << "outputs of neither policy in " << calls << " calls";
  EXPECT_EQ(follower.flying_version(), 1 + kSwaps);
  EXPECT_EQ(follower.accepted(), 1 + kSwaps);
  EXPECT_GT(seen_a, 0u);
  EXPECT_GT(seen_b, 0u) << "act() never ran a swapped-in policy in " << calls << " calls";
}

}  // namespace
}  // namespace l2f::follower
