// The follower's observation (FACTS sections 2 and 5) against the training environment's, and
// its action history at 500 Hz control / 100 Hz history (FACTS section 7) against a hand
// computation.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"
#include "l2f/follower/flight.hpp"
#include "l2f/follower/follower.hpp"
#include "support.hpp"

// Every allocation of this test program, counted (operator new replaced below).
static std::atomic<std::uint64_t> g_allocations{0};

void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace l2f::follower {
namespace {

TEST(FollowerInference, ActAllocatesNothing) {
  Follower follower;
  ASSERT_FALSE(follower.offer(testing::paper_policy(6)));
  StateEstimate s;
  MotorCommands c;
  const std::uint64_t before = g_allocations.load();
  for (int t = 0; t < 1000; ++t) {
    s.position_m[0] = 0.0001f * static_cast<float>(t);
    ASSERT_TRUE(follower.act(s, Reference{}, c));
  }
  EXPECT_EQ(g_allocations.load() - before, 0u) << "heap allocations in 1000 act() calls";
}

TEST(FollowerInference, ActIsDeterministic) {
  Follower a, b;
  ASSERT_FALSE(a.offer(testing::paper_policy(7)));
  ASSERT_FALSE(b.offer(testing::paper_policy(7)));
  StateEstimate s;
  s.angular_velocity_radps = {0.2f, -0.1f, 0.05f};
  for (int t = 0; t < 50; ++t) {
    MotorCommands ca, cb;
    ASSERT_TRUE(a.act(s, Reference{}, ca));
    ASSERT_TRUE(b.act(s, Reference{}, cb));
    ASSERT_EQ(ca.action, cb.action) << "tick " << t;
    ASSERT_EQ(ca.pwm, cb.pwm) << "tick " << t;
  }
}

TEST(FollowerObservation, EqualsTheEnvironmentsCleanActorObservation) {
  // At 100 Hz the follower's history is the environment's: the whole 146 values must agree.
  FollowerOptions options;
  options.control_rate_hz = 100;
  Follower follower(options);
  ASSERT_FALSE(follower.offer(testing::paper_policy(3)));
  const auto params = environment_parameters<float>(config::EnvironmentConfig{});
  QuadrotorEnvironment<float> env(params);
  Rng rng(11);
  env.reset(rng, true);
  std::vector<float> expected(146);
  int compared = 0;
  for (int step = 0; step < 40; ++step) {
    const auto& s = env.state();
    bool inside_clips = true;
    for (int i = 0; i < 3; ++i)
      inside_clips = inside_clips && std::abs(s.position_m[i]) < 0.6f && std::abs(s.linear_velocity_mps[i]) < 2.f;
    if (!inside_clips) break;
    env.observe_actor_clean(expected.data());
    MotorCommands commands;
    ASSERT_TRUE(follower.act(estimate(s, params, nullptr), Reference{}, commands));
    for (int i = 0; i < 146; ++i)
      ASSERT_EQ(follower.last_observation()[i], expected[static_cast<std::size_t>(i)])
          << "observation value " << i << " at step " << step;
    ++compared;
    if (env.step(commands.action).terminated()) break;
  }
  EXPECT_GE(compared, 5) << "steps compared before the state left the clips";
}

TEST(FollowerObservation, ClipsOffsetsPerAxis) {
  StateEstimate s;
  s.position_m = {1.0f, -0.7f, 0.2f};
  s.linear_velocity_mps = {3.f, -2.5f, 0.1f};
  Reference r;
  r.position_m = {0.f, 0.f, 0.1f};
  r.linear_velocity_mps = {0.f, 0.f, 0.5f};
  float out[18];
  observe_state(s, r, 0.6f, 2.f, out);
  const float expected_p[3] = {0.6f, -0.6f, 0.2f - 0.1f};
  const float expected_v[3] = {2.f, -2.f, 0.1f - 0.5f};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(out[i], expected_p[i]) << "position offset axis " << i;
    EXPECT_EQ(out[12 + i], expected_v[i]) << "velocity offset axis " << i;
  }
}

TEST(FollowerHistory, NewestSlotIsTheMeanOfTheCurrentWindow) {
  // 500 Hz control, 100 Hz history: 5 ticks per slot. Outputs a_t = 0.125 (t + 1) on motor 0.
  WindowedActionHistory h(5);
  h.reset(0.f);
  auto newest = [&](int back) { return h.window()[4 * (31 - back)]; };
  const float hand[7][3] = {
      // newest, second newest, third newest after tick t
      {0.125f, 0.f, 0.f},    // a0
      {0.1875f, 0.f, 0.f},   // (a0 + a1) / 2
      {0.25f, 0.f, 0.f},     // (a0 + a1 + a2) / 3
      {0.3125f, 0.f, 0.f},   // mean a0..a3
      {0.375f, 0.f, 0.f},    // mean a0..a4: the window is complete
      {0.75f, 0.375f, 0.f},  // a5 opens the next slot
      {0.8125f, 0.375f, 0.f},
  };
  for (int t = 0; t < 7; ++t) {
    const float a = 0.125f * static_cast<float>(t + 1);
    h.record({a, -a, 0.f, 1.f});
    for (int back = 0; back < 3; ++back)
      EXPECT_EQ(newest(back), hand[t][back]) << "slot " << back << " back from the newest after tick " << t;
    EXPECT_EQ(h.window()[4 * 31 + 1], -hand[t][0]) << "motor 1 after tick " << t;
    EXPECT_EQ(h.window()[4 * 31 + 3], 1.f) << "motor 3 after tick " << t;
  }
  // Every older slot still holds the initial 0 of training and evaluation (FACTS section 2).
  for (int k = 0; k < 30 * 4; ++k) EXPECT_EQ(h.window()[k], 0.f) << "history value " << k;
}

TEST(FollowerHistory, ObservationAtEachTickShowsTheWindowSoFar) {
  Follower follower;  // 500 Hz control, 100 Hz history
  ASSERT_FALSE(follower.offer(testing::paper_policy(4)));
  std::vector<std::array<float, 4>> outputs;
  StateEstimate s;
  s.position_m = {0.05f, 0.f, -0.1f};
  for (int t = 0; t < 12; ++t) {
    MotorCommands c;
    ASSERT_TRUE(follower.act(s, Reference{}, c));
    const float* h = follower.last_observation() + 18;
    // Before tick t: window w = t / 5 has ticks 5w .. t-1 so far; at its first tick the newest
    // slot still holds the previous window's mean.
    const int w = t / 5, j = t % 5;
    const int first = j == 0 ? 5 * (w - 1) : 5 * w;
    const int count = j == 0 ? 5 : j;
    for (std::size_t m = 0; m < 4; ++m) {
      float sum = 0;
      if (first >= 0)
        for (int k = first; k < first + count; ++k) sum += outputs[static_cast<std::size_t>(k)][m];
      const float expected = first >= 0 ? sum / static_cast<float>(count) : 0.f;
      EXPECT_EQ(h[4 * 31 + m], expected) << "newest slot, motor " << m << ", tick " << t;
    }
    outputs.push_back(c.action);
  }
}

}  // namespace
}  // namespace l2f::follower
