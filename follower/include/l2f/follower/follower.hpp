// The flight-stack side of the policy topic (ROADMAP "flight-stack side", issue 15): a follower
// that admits a received policy only through its gates, swaps it in without tearing while the
// control thread flies, and turns a state estimate into four motor commands once per control
// tick at 500 Hz while the action history advances at 100 Hz (docs/reference/FACTS.md section 7).
// Part of l2f::follower_core: no Protobuf, no DDS, no allocation in act().
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

#include "l2f/follower/policy.hpp"

namespace l2f::follower {

// Why a policy was not swapped in: `reason` is one of the names below (the key of the counts
// and of the metrics), `detail` the values that failed.
struct Rejection {
  std::string reason;
  std::string detail;
};

namespace reason {
inline constexpr const char* kFormatVersion = "format_version";          // not kFormatVersion
inline constexpr const char* kMalformed = "malformed";                   // sizes that do not add up, non-finite values
inline constexpr const char* kArchitecture = "architecture";             // layers this controller does not fly
inline constexpr const char* kObservationLayout = "observation_layout";  // layout name, size or history length
inline constexpr const char* kActionHistoryRate = "action_history_rate";  // not the follower's history rate
inline constexpr const char* kChecksum = "checksum";                     // CRC-32 of the canonical bytes differs
inline constexpr const char* kTestVector = "test_vector";                // the network does not reproduce its own pair
inline constexpr const char* kRun = "run";                               // another run than the pinned / followed one
inline constexpr const char* kPinnedVersion = "pinned_version";          // the operator pinned another version
inline constexpr const char* kVersion = "version";                       // not above the version flying
}  // namespace reason

// Largest |network(test_observation) - test_action| accepted, per motor: far below what a wrong
// weight causes, above float rounding of another summation order.
inline constexpr float kTestVectorTolerance = 1e-5f;

// The gates that look at the description alone (format, structure, architecture, layout,
// history rate, checksum), in that order; nullopt when it passes them all.
std::optional<Rejection> check_description(const PolicyDescription& policy, double action_history_rate_hz);
// The embedded test vector reproduced by `compiled` within kTestVectorTolerance.
std::optional<Rejection> check_test_vector(const PolicyDescription& policy, const CompiledPolicy& compiled);

// What the flight stack's estimator knows, at the control rate.
struct StateEstimate {
  std::array<float, 3> position_m{};                     // world frame
  std::array<float, 4> orientation{1.f, 0.f, 0.f, 0.f};  // unit quaternion w, x, y, z, body to world
  std::array<float, 3> linear_velocity_mps{};            // world frame
  std::array<float, 3> angular_velocity_radps{};         // body frame (gyro)
};

// Where the vehicle should be (hover: the origin at rest; tracking: FACTS section 5).
struct Reference {
  std::array<float, 3> position_m{};
  std::array<float, 3> linear_velocity_mps{};
};

struct MotorCommands {
  // Normalized throttle command a in [-1, 1] per motor (R0..R3), u = (a + 1) / 2.
  std::array<float, 4> action{};
  // (a + 1) / 2 * 65535, rounded and clamped (FACTS section 7).
  std::array<std::uint16_t, 4> pwm{};
};

std::uint16_t to_pwm(float action);

// The actor observation of FACTS section 2 without the action history: clip(p - p_ref), R(q)
// row-major (l2f::rotation_matrix's formula, q used as given), clip(v - v_ref), body rates;
// position and velocity clipped per axis (FACTS section 5).
void observe_state(const StateEstimate& state, const Reference& reference, float position_clip_m,
                   float velocity_clip_mps, float* out18);

// The action history of FACTS section 7: 32 slots, oldest first, advancing once per
// `ticks_per_slot` control ticks (500 Hz / 100 Hz = 5). record() is called with every tick's
// output: the first tick of a window pushes a new newest slot, the later ones replace it by the
// mean of the window's outputs so far, so the newest slot always holds the mean of the current
// window. With ticks_per_slot 1 this is the training environment's history (the newest slot
// the action just applied). Fixed storage: nothing allocates.
class WindowedActionHistory {
 public:
  explicit WindowedActionHistory(int ticks_per_slot = 5);
  // Every slot to `value` (0: the sampled starts of training and evaluation, FACTS section 2),
  // a new window starting with the next record().
  void reset(float value = 0.f);
  void record(const std::array<float, 4>& output);
  // 32 x 4 values, oldest first.
  const float* window() const { return &ring_[static_cast<std::size_t>(head_) * kActionSize]; }
  int ticks_per_slot() const { return ticks_per_slot_; }

 private:
  static constexpr int kSlots = static_cast<int>(kHistoryLength);
  void write_newest(const std::array<float, 4>& action);
  int ticks_per_slot_;
  // Stored twice in a 2H ring so that the window is contiguous (as l2f::ActionHistory).
  std::array<float, 2 * kHistoryLength * kActionSize> ring_{};
  int head_ = 0;
  std::array<float, 4> window_sum_{};
  int window_ticks_ = 0;
};

struct FollowerOptions {
  // Rate act() is called at, and the rate a policy's history must advance at (FACTS section 7);
  // the first must be a whole multiple of the second.
  double control_rate_hz = 500;
  double action_history_rate_hz = 100;
  // Operator pins: only this run (empty: the run of the first policy accepted), only this
  // version (and so no swap once it flies).
  std::string pinned_run;
  std::optional<std::uint64_t> pinned_version;
};

// Gates and flies policies. offer() may be called from any thread (offers are serialized); act()
// from one control thread at a time, concurrently with offers: it reads the flying policy through
// an atomic pointer guarded by a hazard pointer, so a swap never shows it half a policy, and the
// policy a swap replaced is freed by the offering thread only once act() no longer holds it.
class Follower {
 public:
  explicit Follower(FollowerOptions options = {});
  ~Follower();
  Follower(const Follower&) = delete;
  Follower& operator=(const Follower&) = delete;

  // Runs every gate; on a pass the policy flies from the next act(), otherwise the rejection is
  // counted by reason and the policy flying keeps flying.
  std::optional<Rejection> offer(const PolicyDescription& policy);
  void pin_run(const std::string& run_id);
  void pin_version(std::uint64_t version);

  // One control tick: the observation of `state` relative to `reference` with the action
  // history, the flying policy's four commands in `out`, and the history advanced. False (and
  // `out` untouched, the history unchanged) while no policy flies.
  bool act(const StateEstimate& state, const Reference& reference, MotorCommands& out);
  // Every history slot to `value` (control thread only).
  void reset_history(float value = 0.f) { history_.reset(value); }
  // The observation of the last act() (146 values; control thread only).
  const float* last_observation() const { return observation_.data(); }
  const WindowedActionHistory& history() const { return history_; }

  // Any thread.
  std::uint64_t flying_version() const { return flying_version_.load(std::memory_order_acquire); }
  bool flying() const { return has_policy_.load(std::memory_order_acquire); }
  // The run of the policy flying (empty before the first).
  std::string flying_run() const;
  std::uint64_t accepted() const;
  std::map<std::string, std::uint64_t> rejections() const;
  std::uint64_t rejected() const;
  const FollowerOptions& options() const { return options_; }

 private:
  const CompiledPolicy* acquire();
  std::optional<Rejection> gate(const PolicyDescription& policy) const;

  FollowerOptions options_;
  std::atomic<const CompiledPolicy*> current_{nullptr};
  std::atomic<const CompiledPolicy*> hazard_{nullptr};
  std::atomic<std::uint64_t> flying_version_{0};
  std::atomic<bool> has_policy_{false};

  mutable std::mutex mutex_;  // guards what offer() and the pins change
  std::string followed_run_;
  std::string flying_run_;
  std::uint64_t accepted_ = 0;
  std::map<std::string, std::uint64_t> rejections_;

  // Control thread only.
  WindowedActionHistory history_;
  std::array<float, kObservationSize> observation_{};
  CompiledPolicy::Workspace workspace_;
};

}  // namespace l2f::follower
