// Gates, observation, action history and the hazard-pointer swap (l2f/follower/follower.hpp).
#include "l2f/follower/follower.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <thread>

namespace l2f::follower {
namespace {

std::string layer_name(std::size_t l) { return "layer " + std::to_string(l); }

bool all_finite(const std::vector<float>& values) {
  return std::all_of(values.begin(), values.end(), [](float v) { return std::isfinite(v); });
}

bool bounded_output(std::uint32_t activation) {
  return activation == kActivationTanh || activation == kActivationFastTanh;
}

}  // namespace

std::optional<Rejection> check_description(const PolicyDescription& p, double action_history_rate_hz) {
  if (p.format_version != kFormatVersion)
    return Rejection{reason::kFormatVersion, "format version " + std::to_string(p.format_version) +
                                                 ", this follower reads " + std::to_string(kFormatVersion)};
  // Structure: every layer's values present and chained, everything finite.
  if (p.layers.empty()) return Rejection{reason::kMalformed, "no layers"};
  for (std::size_t l = 0; l < p.layers.size(); ++l) {
    const Layer& L = p.layers[l];
    if (L.input_size == 0 || L.output_size == 0 || L.input_size > 65536 || L.output_size > 65536)
      return Rejection{reason::kMalformed, layer_name(l) + " of size " + std::to_string(L.input_size) + " x " +
                                               std::to_string(L.output_size)};
    if (l > 0 && L.input_size != p.layers[l - 1].output_size)
      return Rejection{reason::kMalformed, layer_name(l) + " input size " + std::to_string(L.input_size) +
                                               " != previous output size " +
                                               std::to_string(p.layers[l - 1].output_size)};
    if (L.weights.size() != std::size_t{L.input_size} * L.output_size || L.biases.size() != L.output_size)
      return Rejection{reason::kMalformed, layer_name(l) + " has " + std::to_string(L.weights.size()) + " weights and " +
                                               std::to_string(L.biases.size()) + " biases for " +
                                               std::to_string(L.output_size) + " x " + std::to_string(L.input_size)};
    if (!all_finite(L.weights) || !all_finite(L.biases))
      return Rejection{reason::kMalformed, layer_name(l) + " has non-finite parameters"};
  }
  if (p.test_observation.size() != p.layers.front().input_size || p.test_action.size() != p.layers.back().output_size)
    return Rejection{reason::kMalformed, "test vector of " + std::to_string(p.test_observation.size()) + " + " +
                                             std::to_string(p.test_action.size()) + " values"};
  if (!all_finite(p.test_observation) || !all_finite(p.test_action))
    return Rejection{reason::kMalformed, "non-finite test vector"};
  if (!(p.position_offset_clip_m > 0) || !(p.velocity_offset_clip_mps > 0) || !std::isfinite(p.position_offset_clip_m) ||
      !std::isfinite(p.velocity_offset_clip_mps))
    return Rejection{reason::kMalformed, "offset clips " + std::to_string(p.position_offset_clip_m) + " m, " +
                                             std::to_string(p.velocity_offset_clip_mps) + " m/s"};
  // Architecture (FACTS sections 2 and 4): 146 in, hidden layers of known activations, 4 bounded outputs.
  const Layer& first = p.layers.front();
  const Layer& last = p.layers.back();
  if (first.input_size != kObservationSize || last.output_size != kActionSize || p.action_size != kActionSize)
    return Rejection{reason::kArchitecture, "network " + std::to_string(first.input_size) + " -> " +
                                                std::to_string(last.output_size) + " (action_size " +
                                                std::to_string(p.action_size) + "), this controller flies " +
                                                std::to_string(kObservationSize) + " -> " +
                                                std::to_string(kActionSize)};
  if (p.layers.size() < 2 || p.layers.size() > kMaxHiddenLayers + 1)
    return Rejection{reason::kArchitecture, std::to_string(p.layers.size() - 1) + " hidden layers, supported 1 to " +
                                                std::to_string(kMaxHiddenLayers)};
  for (std::size_t l = 0; l + 1 < p.layers.size(); ++l) {
    const Layer& L = p.layers[l];
    if (L.output_size > kMaxWidth)
      return Rejection{reason::kArchitecture, layer_name(l) + " has " + std::to_string(L.output_size) +
                                                  " units, at most " + std::to_string(kMaxWidth) + " supported"};
    if (L.activation > kActivationIdentity)
      return Rejection{reason::kArchitecture, layer_name(l) + " has unknown activation " + std::to_string(L.activation)};
  }
  if (!bounded_output(last.activation))
    return Rejection{reason::kArchitecture, std::string("output activation ") + activation_name(last.activation) +
                                                " (" + std::to_string(last.activation) +
                                                "), this controller needs tanh or fast_tanh (actions in [-1, 1])"};
  // Observation layout (FACTS section 2).
  if (p.observation_layout != kObservationLayout || p.observation_size != kObservationSize ||
      p.action_history_length != kHistoryLength)
    return Rejection{reason::kObservationLayout, "layout '" + p.observation_layout + "' of " +
                                                     std::to_string(p.observation_size) + " values, history " +
                                                     std::to_string(p.action_history_length) + "; supported '" +
                                                     kObservationLayout + "'"};
  if (p.action_history_rate_hz != action_history_rate_hz)
    return Rejection{reason::kActionHistoryRate, "history advances at " + std::to_string(p.action_history_rate_hz) +
                                                     " Hz, this follower at " + std::to_string(action_history_rate_hz)};
  const std::uint32_t checksum = compute_checksum(p);
  if (checksum != p.checksum_crc32) {
    char text[80];
    std::snprintf(text, sizeof text, "stored 0x%08x, computed 0x%08x", p.checksum_crc32, checksum);
    return Rejection{reason::kChecksum, text};
  }
  return std::nullopt;
}

std::optional<Rejection> check_test_vector(const PolicyDescription& p, const CompiledPolicy& compiled) {
  std::array<float, kActionSize> action{};
  CompiledPolicy::Workspace workspace;
  compiled.forward(p.test_observation.data(), action.data(), workspace);
  for (std::size_t i = 0; i < kActionSize; ++i)
    if (!(std::abs(action[i] - p.test_action[i]) <= kTestVectorTolerance))
      return Rejection{reason::kTestVector, "motor " + std::to_string(i) + ": network gives " +
                                                std::to_string(action[i]) + ", snapshot says " +
                                                std::to_string(p.test_action[i])};
  return std::nullopt;
}

std::uint16_t to_pwm(float action) {
  const float pwm = std::round((std::clamp(action, -1.f, 1.f) + 1.f) / 2.f * 65535.f);
  return static_cast<std::uint16_t>(std::clamp(pwm, 0.f, 65535.f));
}

void observe_state(const StateEstimate& s, const Reference& r, float position_clip_m, float velocity_clip_mps,
                   float* out) {
  const float w = s.orientation[0], x = s.orientation[1], y = s.orientation[2], z = s.orientation[3];
  for (int i = 0; i < 3; ++i) out[i] = std::clamp(s.position_m[i] - r.position_m[i], -position_clip_m, position_clip_m);
  // R(q) row-major, l2f::rotation_matrix (common/include/l2f/quadrotor.hpp) term for term.
  const float R[9] = {1.f - 2.f * (y * y + z * z), 2.f * (x * y - w * z), 2.f * (x * z + w * y),
                      2.f * (x * y + w * z), 1.f - 2.f * (x * x + z * z), 2.f * (y * z - w * x),
                      2.f * (x * z - w * y), 2.f * (y * z + w * x), 1.f - 2.f * (x * x + y * y)};
  for (int i = 0; i < 9; ++i) out[3 + i] = R[i];
  for (int i = 0; i < 3; ++i)
    out[12 + i] = std::clamp(s.linear_velocity_mps[i] - r.linear_velocity_mps[i], -velocity_clip_mps, velocity_clip_mps);
  for (int i = 0; i < 3; ++i) out[15 + i] = s.angular_velocity_radps[i];
}

WindowedActionHistory::WindowedActionHistory(int ticks_per_slot) : ticks_per_slot_(std::max(ticks_per_slot, 1)) {}

void WindowedActionHistory::reset(float value) {
  ring_.fill(value);
  head_ = 0;
  window_ticks_ = 0;
  window_sum_ = {};
}

void WindowedActionHistory::write_newest(const std::array<float, 4>& action) {
  const int newest = (head_ + kSlots - 1) % kSlots;
  float* a = &ring_[static_cast<std::size_t>(newest) * kActionSize];
  float* b = &ring_[static_cast<std::size_t>(newest + kSlots) * kActionSize];
  for (std::size_t i = 0; i < kActionSize; ++i) a[i] = b[i] = action[i];
}

void WindowedActionHistory::record(const std::array<float, 4>& output) {
  if (window_ticks_ == 0) {
    // A new window: the oldest slot falls out and the newest becomes this output.
    head_ = (head_ + 1) % kSlots;
    window_sum_ = {};
  }
  ++window_ticks_;
  std::array<float, 4> mean{};
  for (std::size_t i = 0; i < kActionSize; ++i) {
    window_sum_[i] += output[i];
    mean[i] = window_sum_[i] / static_cast<float>(window_ticks_);
  }
  write_newest(mean);
  if (window_ticks_ == ticks_per_slot_) window_ticks_ = 0;
}

Follower::Follower(FollowerOptions options)
    : options_(std::move(options)),
      followed_run_(options_.pinned_run),
      history_(static_cast<int>(std::lround(options_.control_rate_hz / options_.action_history_rate_hz))) {
  const double ratio = options_.control_rate_hz / options_.action_history_rate_hz;
  if (!(options_.action_history_rate_hz > 0) || !(ratio >= 1) || std::abs(ratio - std::round(ratio)) > 1e-9)
    throw std::invalid_argument("follower: control rate " + std::to_string(options_.control_rate_hz) +
                                " Hz is not a whole multiple of the history rate " +
                                std::to_string(options_.action_history_rate_hz) + " Hz (FACTS section 7)");
}

Follower::~Follower() { delete current_.load(); }

void Follower::pin_run(const std::string& run_id) {
  const std::lock_guard lock(mutex_);
  options_.pinned_run = run_id;
  followed_run_ = run_id;
}

void Follower::pin_version(std::uint64_t version) {
  const std::lock_guard lock(mutex_);
  options_.pinned_version = version;
}

std::optional<Rejection> Follower::gate(const PolicyDescription& p) const {
  if (auto rejection = check_description(p, options_.action_history_rate_hz)) return rejection;
  // A follower never mixes runs: without a pin it keeps to the run of its first policy.
  if (!followed_run_.empty() && p.run_id != followed_run_)
    return Rejection{reason::kRun, "run '" + p.run_id + "', following '" + followed_run_ + "'"};
  if (options_.pinned_version && p.policy_version != *options_.pinned_version)
    return Rejection{reason::kPinnedVersion, "version " + std::to_string(p.policy_version) + ", pinned " +
                                                 std::to_string(*options_.pinned_version)};
  const std::uint64_t flying = flying_version_.load();
  if (has_policy_.load() && p.policy_version <= flying)
    return Rejection{reason::kVersion, "version " + std::to_string(p.policy_version) + ", flying " +
                                           std::to_string(flying)};
  return std::nullopt;
}

std::optional<Rejection> Follower::offer(const PolicyDescription& p) {
  const std::lock_guard lock(mutex_);
  auto rejection = gate(p);
  std::unique_ptr<const CompiledPolicy> fresh;
  if (!rejection) {
    fresh = std::make_unique<const CompiledPolicy>(p);
    rejection = check_test_vector(p, *fresh);
  }
  if (rejection) {
    ++rejections_[rejection->reason];
    return rejection;
  }
  const CompiledPolicy* old = current_.exchange(fresh.release(), std::memory_order_seq_cst);
  flying_version_.store(p.policy_version, std::memory_order_release);
  has_policy_.store(true, std::memory_order_release);
  if (followed_run_.empty()) followed_run_ = p.run_id;
  flying_run_ = p.run_id;
  ++accepted_;
  // The control thread may still be inside act() with `old`: free it once its hazard moved on
  // (at most one act() call, microseconds).
  while (hazard_.load(std::memory_order_seq_cst) == old && old != nullptr) std::this_thread::yield();
  delete old;
  return std::nullopt;
}

const CompiledPolicy* Follower::acquire() {
  const CompiledPolicy* p = current_.load(std::memory_order_seq_cst);
  for (;;) {
    hazard_.store(p, std::memory_order_seq_cst);
    // Published before the swap's check of the hazard, or the swap is seen here: either way the
    // policy held is not freed while in use.
    const CompiledPolicy* again = current_.load(std::memory_order_seq_cst);
    if (again == p) return p;
    p = again;
  }
}

bool Follower::act(const StateEstimate& state, const Reference& reference, MotorCommands& out) {
  const CompiledPolicy* policy = acquire();
  if (policy == nullptr) {
    hazard_.store(nullptr, std::memory_order_release);
    return false;
  }
  observe_state(state, reference, policy->position_offset_clip_m(), policy->velocity_offset_clip_mps(),
                observation_.data());
  const float* history = history_.window();
  std::copy(history, history + kHistoryLength * kActionSize, observation_.begin() + kStateSize);
  std::array<float, kActionSize> action{};
  policy->forward(observation_.data(), action.data(), workspace_);
  hazard_.store(nullptr, std::memory_order_release);
  for (std::size_t i = 0; i < kActionSize; ++i) {
    out.action[i] = std::clamp(action[i], -1.f, 1.f);
    out.pwm[i] = to_pwm(out.action[i]);
  }
  history_.record(out.action);
  return true;
}

std::string Follower::flying_run() const {
  const std::lock_guard lock(mutex_);
  return flying_run_;
}

std::uint64_t Follower::accepted() const {
  const std::lock_guard lock(mutex_);
  return accepted_;
}

std::map<std::string, std::uint64_t> Follower::rejections() const {
  const std::lock_guard lock(mutex_);
  return rejections_;
}

std::uint64_t Follower::rejected() const {
  const std::lock_guard lock(mutex_);
  std::uint64_t total = 0;
  for (const auto& [name, count] : rejections_) total += count;
  return total;
}

}  // namespace l2f::follower
