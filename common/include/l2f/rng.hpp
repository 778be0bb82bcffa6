// Seeded pseudo-random numbers for simulation, exploration and sampling.
//
// xoshiro256++ (Blackman and Vigna, 2019) seeded through splitmix64: fast, small state, and the
// same sequence on every platform, so checkpoints that store the state resume bit for bit.
// Normal samples use the Box-Muller transform and keep the second value of each pair.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace l2f {

class Rng {
 public:
  // Everything needed to continue the stream exactly (stored in checkpoints).
  struct State {
    std::array<std::uint64_t, 4> s{};
    double cached_normal = 0.0;
    bool has_cached_normal = false;
  };

  explicit Rng(std::uint64_t seed = 0) { reseed(seed); }

  void reseed(std::uint64_t seed) {
    std::uint64_t x = seed;
    for (auto& word : state_.s) word = splitmix64(x);
    state_.has_cached_normal = false;
    state_.cached_normal = 0.0;
  }

  // A generator whose stream depends on (seed, stream) only: used for per-episode and per-actor
  // seeds so that streams never overlap by construction of their seeds.
  static Rng derived(std::uint64_t seed, std::uint64_t stream) {
    std::uint64_t x = seed ^ (0x9E3779B97F4A7C15ULL * (stream + 1));
    return Rng(splitmix64(x));
  }

  std::uint64_t next_u64() {
    auto& s = state_.s;
    const std::uint64_t result = rotl(s[0] + s[3], 23) + s[0];
    const std::uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }

  // Uniform in [0, 1) with 53 random bits.
  double uniform01() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform01(); }
  // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift; the bias is below 2^-64 n).
  std::uint64_t uniform_index(std::uint64_t n) {
    return static_cast<std::uint64_t>((static_cast<unsigned __int128>(next_u64()) * n) >> 64);
  }

  // Standard normal.
  double normal() {
    if (state_.has_cached_normal) {
      state_.has_cached_normal = false;
      return state_.cached_normal;
    }
    // 1 - u is in (0, 1], so the logarithm is finite.
    const double u1 = 1.0 - uniform01();
    const double u2 = uniform01();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * std::numbers::pi * u2;
    state_.cached_normal = radius * std::sin(angle);
    state_.has_cached_normal = true;
    return radius * std::cos(angle);
  }
  double normal(double mean, double std) { return mean + std * normal(); }

  // n standard normals in float precision, two per 64-bit draw (Box-Muller on 24-bit
  // uniforms, tails cut at 5.8 sigma), for observation noise on the hot path. It keeps no
  // cached value, so State stays the four words plus the double cache above.
  void fill_normal(float* out, int n) {
    constexpr float kTwoPi = 6.283185307179586f;
    for (int i = 0; i < n; i += 2) {
      const std::uint64_t r = next_u64();
      const float u1 = static_cast<float>((r >> 40) + 1) * 0x1.0p-24f;  // (0, 1]
      const float u2 = static_cast<float>((r >> 16) & 0xFFFFFFu) * 0x1.0p-24f;
      const float radius = std::sqrt(-2.0f * std::log(u1));
      const float angle = kTwoPi * u2;
      out[i] = radius * std::cos(angle);
      if (i + 1 < n) out[i + 1] = radius * std::sin(angle);
    }
  }

  const State& state() const { return state_; }
  void set_state(const State& state) { state_ = state; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix64(std::uint64_t& x) {
    std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }

  State state_;
};

}  // namespace l2f
