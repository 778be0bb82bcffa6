// The follower's DDS subscriber and heartbeat (l2f/follower/dds_follower.hpp).
#include "l2f/follower/dds_follower.hpp"

#include <spdlog/spdlog.h>

namespace l2f::follower {
namespace {

template <typename Sequence>
bool readable(const Sequence& s) {
  return s._length == 0 || s._buffer != nullptr;
}

template <typename Sequence>
auto values(const Sequence& s) {
  using T = std::remove_pointer_t<decltype(s._buffer)>;
  return std::vector<T>(s._buffer, s._buffer + s._length);
}

Rejection malformed(const std::string& detail) { return Rejection{reason::kMalformed, detail}; }

}  // namespace

std::optional<Rejection> from_wire(const l2f_msg_dds__PolicySnapshot_& w, PolicyDescription& p) {
  if (!readable(w.layer_input_sizes) || !readable(w.layer_output_sizes) || !readable(w.layer_activations) ||
      !readable(w.weights) || !readable(w.biases) || !readable(w.test_observation) || !readable(w.test_action))
    return malformed("a sequence with a length but no buffer");
  const std::uint32_t layers = w.layer_input_sizes._length;
  if (w.layer_output_sizes._length != layers || w.layer_activations._length != layers)
    return malformed("layer sequences of " + std::to_string(layers) + ", " +
                     std::to_string(w.layer_output_sizes._length) + " and " +
                     std::to_string(w.layer_activations._length) + " values");
  p = PolicyDescription{};
  p.format_version = w.format_version;
  p.run_id = w.run_id != nullptr ? w.run_id : "";
  p.policy_version = w.policy_version;
  p.training_step = w.training_step;
  p.environment_hash = w.environment_hash;
  std::size_t weights_at = 0, biases_at = 0;
  for (std::uint32_t l = 0; l < layers; ++l) {
    Layer& L = p.layers.emplace_back();
    L.input_size = w.layer_input_sizes._buffer[l];
    L.output_size = w.layer_output_sizes._buffer[l];
    L.activation = w.layer_activations._buffer[l];
    const std::size_t n_weights = std::size_t{L.input_size} * L.output_size;
    if (n_weights > w.weights._length - weights_at || L.output_size > w.biases._length - biases_at)
      return malformed("layer " + std::to_string(l) + " (" + std::to_string(L.output_size) + " x " +
                       std::to_string(L.input_size) + ") runs past the " + std::to_string(w.weights._length) +
                       " weights / " + std::to_string(w.biases._length) + " biases sent");
    L.weights.assign(w.weights._buffer + weights_at, w.weights._buffer + weights_at + n_weights);
    L.biases.assign(w.biases._buffer + biases_at, w.biases._buffer + biases_at + L.output_size);
    weights_at += n_weights;
    biases_at += L.output_size;
  }
  if (weights_at != w.weights._length || biases_at != w.biases._length)
    return malformed(std::to_string(w.weights._length - weights_at) + " weights and " +
                     std::to_string(w.biases._length - biases_at) + " biases left over after the layers");
  p.observation_layout = w.observation_layout != nullptr ? w.observation_layout : "";
  p.observation_size = w.observation_size;
  p.action_size = w.action_size;
  p.action_history_length = w.action_history_length;
  p.action_history_rate_hz = w.action_history_rate_hz;
  p.position_offset_clip_m = w.position_offset_clip_m;
  p.velocity_offset_clip_mps = w.velocity_offset_clip_mps;
  p.test_observation = values(w.test_observation);
  p.test_action = values(w.test_action);
  p.checksum_crc32 = w.checksum_crc32;
  p.hover_throttle = w.hover_throttle;
  return std::nullopt;
}

DdsPolicyFollower::DdsPolicyFollower(const dds::Participant& participant, Follower& follower, const std::string& id)
    : follower_(follower),
      topic_(idl::policy_topic(participant)),
      reader_(participant, topic_, idl::policy_qos()),
      ready_(reader_),
      waitset_(participant),
      reporter_(participant, "follower", id) {
  waitset_.attach(ready_, 1);
}

std::size_t DdsPolicyFollower::poll() {
  std::size_t swapped = 0;
  reader_.take_each<l2f_msg_dds__PolicySnapshot_>([&](const l2f_msg_dds__PolicySnapshot_& wire,
                                                     const dds_sample_info_t&) {
    PolicyDescription policy;
    std::optional<Rejection> rejection = from_wire(wire, policy);
    if (rejection)
      ++wire_rejections_[rejection->reason];
    else
      rejection = follower_.offer(policy);
    if (rejection) {
      log_.warn(rejection->reason, "policy version " + std::to_string(wire.policy_version) + " rejected (" +
                                       rejection->reason + "): " + rejection->detail);
      return;
    }
    ++swapped;
    spdlog::info("flying policy version {} of run {} (training step {})", policy.policy_version, policy.run_id,
                 policy.training_step);
  });
  return swapped;
}

std::map<std::string, std::uint64_t> DdsPolicyFollower::rejections() const {
  auto all = follower_.rejections();
  for (const auto& [reason, count] : wire_rejections_) all[reason] += count;
  return all;
}

std::uint64_t DdsPolicyFollower::rejected() const {
  std::uint64_t total = 0;
  for (const auto& [reason, count] : rejections()) total += count;
  return total;
}

void DdsPolicyFollower::report(bool force) {
  const std::string run = follower_.flying_run();
  const std::string state = follower_.flying() ? "flying run " + run : "waiting_for_policy";
  reporter_.heartbeat(state, follower_.flying_version(), 0, force);
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_metrics_ < metrics_period_) return;
  last_metrics_ = now;
  std::vector<std::pair<std::string, double>> values{
      {"policy_version", static_cast<double>(follower_.flying_version())},
      {"policies_accepted", static_cast<double>(follower_.accepted())},
      {"policies_rejected", static_cast<double>(rejected())}};
  for (const auto& [reason, count] : rejections()) values.emplace_back("rejected_" + reason, static_cast<double>(count));
  reporter_.publish_metrics(0, values);
}

}  // namespace l2f::follower
