#include "l2f/idl/policy.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "l2f/dds/sample.hpp"
#include "wire_checks.hpp"

namespace l2f::idl {
namespace {

using detail::reject;

template <typename Sequence, typename Values>
void assign_sequence(Sequence& sequence, const Values& values) {
  auto* out = dds::resize_sequence(sequence, static_cast<std::uint32_t>(values.size()));
  std::copy(values.begin(), values.end(), out);
}

RejectionOr check_finite(const dds_sequence_float& values, const char* field) {
  const std::size_t bad = detail::first_non_finite(values._buffer, values._length);
  if (bad == values._length) return std::nullopt;
  return reject("non_finite", std::string(field) + "[" + std::to_string(bad) + "] = " + std::to_string(values._buffer[bad]));
}

// Appends count floats (none when the wire left the buffer null).
void append(google::protobuf::RepeatedField<float>& field, const float* values, std::size_t count) {
  if (count > 0) field.Add(values, values + count);
}

}  // namespace

void to_wire(const policy::PolicySnapshot& snapshot, l2f_msg_dds__PolicySnapshot_& wire) {
  const auto layer_count = static_cast<std::uint32_t>(snapshot.layers_size());
  std::size_t weight_count = 0, bias_count = 0;
  for (int l = 0; l < snapshot.layers_size(); ++l) {
    const auto& layer = snapshot.layers(l);
    const std::size_t expected_weights = std::size_t{layer.input_size()} * layer.output_size();
    if (static_cast<std::size_t>(layer.weights_size()) != expected_weights)
      throw std::invalid_argument("policy snapshot layers[" + std::to_string(l) + "] has " +
                                  std::to_string(layer.weights_size()) + " weights, input_size x output_size = " +
                                  std::to_string(expected_weights));
    if (layer.biases_size() != static_cast<int>(layer.output_size()))
      throw std::invalid_argument("policy snapshot layers[" + std::to_string(l) + "] has " +
                                  std::to_string(layer.biases_size()) + " biases, output_size = " +
                                  std::to_string(layer.output_size()));
    weight_count += expected_weights;
    bias_count += layer.output_size();
  }

  wire.format_version = snapshot.format_version();
  dds::assign_string(wire.run_id, snapshot.run_id());
  wire.policy_version = snapshot.policy_version();
  wire.training_step = snapshot.training_step();
  auto* input_sizes = dds::resize_sequence(wire.layer_input_sizes, layer_count);
  auto* output_sizes = dds::resize_sequence(wire.layer_output_sizes, layer_count);
  auto* activations = dds::resize_sequence(wire.layer_activations, layer_count);
  float* weights = dds::resize_sequence(wire.weights, static_cast<std::uint32_t>(weight_count));
  float* biases = dds::resize_sequence(wire.biases, static_cast<std::uint32_t>(bias_count));
  for (int l = 0; l < snapshot.layers_size(); ++l) {
    const auto& layer = snapshot.layers(l);
    input_sizes[l] = layer.input_size();
    output_sizes[l] = layer.output_size();
    activations[l] = static_cast<std::uint32_t>(layer.activation());
    weights = std::copy(layer.weights().begin(), layer.weights().end(), weights);
    biases = std::copy(layer.biases().begin(), layer.biases().end(), biases);
  }
  dds::assign_string(wire.observation_layout, snapshot.observation_layout());
  wire.observation_size = snapshot.observation_size();
  wire.action_size = snapshot.action_size();
  dds::assign_string(wire.action_meaning, snapshot.action_meaning());
  dds::assign_string(wire.motor_order, snapshot.motor_order());
  wire.action_history_length = snapshot.action_history_length();
  wire.action_history_rate_hz = snapshot.action_history_rate_hz();
  wire.position_offset_clip_m = snapshot.position_offset_clip_m();
  wire.velocity_offset_clip_mps = snapshot.velocity_offset_clip_mps();
  assign_sequence(wire.test_observation, snapshot.test_observation());
  assign_sequence(wire.test_action, snapshot.test_action());
  wire.checksum_crc32 = snapshot.checksum_crc32();
  wire.environment_hash = snapshot.environment_hash();
  wire.hover_throttle = snapshot.hover_throttle();
}

RejectionOr from_wire(const l2f_msg_dds__PolicySnapshot_& wire, policy::PolicySnapshot& snapshot) {
  if (wire.format_version != kPolicyFormatVersion)
    return reject("unsupported_format_version", "format_version " + std::to_string(wire.format_version) +
                                                    ", this build reads " + std::to_string(kPolicyFormatVersion));
  for (const auto* sequence : {&wire.layer_input_sizes, &wire.layer_output_sizes, &wire.layer_activations})
    if (detail::malformed(*sequence)) return reject("malformed_sequence", "a layer sequence has a length but no buffer");
  for (const auto* sequence : {&wire.weights, &wire.biases, &wire.test_observation, &wire.test_action})
    if (detail::malformed(*sequence)) return reject("malformed_sequence", "a float sequence has a length but no buffer");

  const std::uint32_t layer_count = wire.layer_input_sizes._length;
  if (wire.layer_output_sizes._length != layer_count || wire.layer_activations._length != layer_count)
    return reject("layer_count_mismatch", std::to_string(layer_count) + " input sizes, " +
                                              std::to_string(wire.layer_output_sizes._length) + " output sizes, " +
                                              std::to_string(wire.layer_activations._length) + " activations");
  std::uint64_t weight_count = 0, bias_count = 0;
  for (std::uint32_t l = 0; l < layer_count; ++l) {
    const std::string where = "layer " + std::to_string(l);
    const std::uint32_t input_size = wire.layer_input_sizes._buffer[l];
    const std::uint32_t output_size = wire.layer_output_sizes._buffer[l];
    if (!policy::LayerActivation_IsValid(static_cast<int>(wire.layer_activations._buffer[l])))
      return reject("unknown_activation", where + " activation " + std::to_string(wire.layer_activations._buffer[l]));
    if (input_size == 0 || output_size == 0)
      return reject("layer_size", where + " is " + std::to_string(input_size) + " -> " + std::to_string(output_size));
    if (l > 0 && input_size != wire.layer_output_sizes._buffer[l - 1])
      return reject("layer_chain", where + " input size " + std::to_string(input_size) + ", layer " +
                                       std::to_string(l - 1) + " output size " +
                                       std::to_string(wire.layer_output_sizes._buffer[l - 1]));
    weight_count += std::uint64_t{input_size} * output_size;
    bias_count += output_size;
  }
  if (wire.weights._length != weight_count)
    return reject("weights_size", std::to_string(wire.weights._length) + " weights, the layers need " +
                                      std::to_string(weight_count));
  if (wire.biases._length != bias_count)
    return reject("biases_size",
                  std::to_string(wire.biases._length) + " biases, the layers need " + std::to_string(bias_count));
  if (layer_count > 0) {
    const std::uint32_t inputs = wire.layer_input_sizes._buffer[0];
    const std::uint32_t outputs = wire.layer_output_sizes._buffer[layer_count - 1];
    if (wire.test_observation._length != 0 && wire.test_observation._length != inputs)
      return reject("test_vector_size", "test_observation has " + std::to_string(wire.test_observation._length) +
                                            " values, the network takes " + std::to_string(inputs));
    if (wire.test_action._length != 0 && wire.test_action._length != outputs)
      return reject("test_vector_size", "test_action has " + std::to_string(wire.test_action._length) +
                                            " values, the network gives " + std::to_string(outputs));
  }
  if (auto r = check_finite(wire.weights, "weights")) return r;
  if (auto r = check_finite(wire.biases, "biases")) return r;
  if (auto r = check_finite(wire.test_observation, "test_observation")) return r;
  if (auto r = check_finite(wire.test_action, "test_action")) return r;

  snapshot.Clear();
  snapshot.set_format_version(wire.format_version);
  snapshot.set_run_id(detail::string_or_empty(wire.run_id));
  snapshot.set_policy_version(wire.policy_version);
  snapshot.set_training_step(wire.training_step);
  const float* weights = wire.weights._buffer;
  const float* biases = wire.biases._buffer;
  for (std::uint32_t l = 0; l < layer_count; ++l) {
    auto* layer = snapshot.add_layers();
    const std::uint32_t input_size = wire.layer_input_sizes._buffer[l];
    const std::uint32_t output_size = wire.layer_output_sizes._buffer[l];
    layer->set_input_size(input_size);
    layer->set_output_size(output_size);
    layer->set_activation(static_cast<policy::LayerActivation>(wire.layer_activations._buffer[l]));
    const std::size_t count = std::size_t{input_size} * output_size;
    append(*layer->mutable_weights(), weights, count);
    append(*layer->mutable_biases(), biases, output_size);
    weights += count;
    biases += output_size;
  }
  snapshot.set_observation_layout(detail::string_or_empty(wire.observation_layout));
  snapshot.set_observation_size(wire.observation_size);
  snapshot.set_action_size(wire.action_size);
  snapshot.set_action_meaning(detail::string_or_empty(wire.action_meaning));
  snapshot.set_motor_order(detail::string_or_empty(wire.motor_order));
  snapshot.set_action_history_length(wire.action_history_length);
  snapshot.set_action_history_rate_hz(wire.action_history_rate_hz);
  snapshot.set_position_offset_clip_m(wire.position_offset_clip_m);
  snapshot.set_velocity_offset_clip_mps(wire.velocity_offset_clip_mps);
  append(*snapshot.mutable_test_observation(), wire.test_observation._buffer, wire.test_observation._length);
  append(*snapshot.mutable_test_action(), wire.test_action._buffer, wire.test_action._length);
  snapshot.set_checksum_crc32(wire.checksum_crc32);
  snapshot.set_environment_hash(wire.environment_hash);
  snapshot.set_hover_throttle(wire.hover_throttle);
  return std::nullopt;
}

}  // namespace l2f::idl
