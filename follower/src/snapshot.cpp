// policy.pb to PolicyDescription (l2f/follower/snapshot.hpp).
#include "l2f/follower/snapshot.hpp"

#include <cerrno>
#include <cstring>

#include "l2f/file_io.hpp"

namespace l2f::follower {

PolicyDescription from_snapshot(const policy::PolicySnapshot& s) {
  PolicyDescription p;
  p.format_version = s.format_version();
  p.run_id = s.run_id();
  p.policy_version = s.policy_version();
  p.training_step = s.training_step();
  p.environment_hash = s.environment_hash();
  for (const auto& layer : s.layers()) {
    Layer& L = p.layers.emplace_back();
    L.input_size = layer.input_size();
    L.output_size = layer.output_size();
    L.activation = static_cast<std::uint32_t>(layer.activation());
    L.weights.assign(layer.weights().begin(), layer.weights().end());
    L.biases.assign(layer.biases().begin(), layer.biases().end());
  }
  p.observation_layout = s.observation_layout();
  p.observation_size = s.observation_size();
  p.action_size = s.action_size();
  p.action_history_length = s.action_history_length();
  p.action_history_rate_hz = s.action_history_rate_hz();
  p.position_offset_clip_m = s.position_offset_clip_m();
  p.velocity_offset_clip_mps = s.velocity_offset_clip_mps();
  p.test_observation.assign(s.test_observation().begin(), s.test_observation().end());
  p.test_action.assign(s.test_action().begin(), s.test_action().end());
  p.checksum_crc32 = s.checksum_crc32();
  p.hover_throttle = s.hover_throttle();
  return p;
}

PolicyDescription load_policy_file(const std::string& path) {
  const auto bytes = read_file(path);
  if (!bytes) throw std::runtime_error("cannot open policy snapshot " + path + ": " + std::strerror(errno));
  policy::PolicySnapshot snapshot;
  if (bytes->empty() || !snapshot.ParseFromString(*bytes))
    throw std::runtime_error("policy snapshot " + path + " is not a valid PolicySnapshot message (" +
                             std::to_string(bytes->size()) + " bytes)");
  return from_snapshot(snapshot);
}

}  // namespace l2f::follower
