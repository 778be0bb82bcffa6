// The plain policy description, its checksum and the compiled network (l2f/follower/policy.hpp).
#include "l2f/follower/policy.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace l2f::follower {
namespace {

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

std::uint32_t crc_u32(std::uint32_t crc, std::uint32_t v) {
  const unsigned char bytes[4] = {static_cast<unsigned char>(v & 0xFF), static_cast<unsigned char>((v >> 8) & 0xFF),
                                  static_cast<unsigned char>((v >> 16) & 0xFF), static_cast<unsigned char>(v >> 24)};
  return crc32(bytes, sizeof bytes, crc);
}

// The float32 values as little-endian bytes (the canonical order, whatever the host's).
std::uint32_t crc_floats(std::uint32_t crc, const std::vector<float>& values) {
  if constexpr (std::endian::native == std::endian::little) {
    return crc32(values.data(), values.size() * sizeof(float), crc);
  } else {
    for (float f : values) crc = crc_u32(crc, std::bit_cast<std::uint32_t>(f));
    return crc;
  }
}

}  // namespace

const char* activation_name(std::uint32_t activation) {
  switch (activation) {
    case kActivationTanh: return "tanh";
    case kActivationFastTanh: return "fast_tanh";
    case kActivationRelu: return "relu";
    case kActivationIdentity: return "identity";
    default: return "unknown";
  }
}

std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t c = ~crc;
  while (bytes-- > 0) c = kCrcTable[(c ^ *p++) & 0xFF] ^ (c >> 8);
  return ~c;
}

std::uint32_t compute_checksum(const PolicyDescription& policy) {
  std::uint32_t crc = crc_u32(0, static_cast<std::uint32_t>(policy.layers.size()));
  for (const Layer& layer : policy.layers) {
    crc = crc_u32(crc, layer.input_size);
    crc = crc_u32(crc, layer.output_size);
    crc = crc_u32(crc, layer.activation);
  }
  for (const Layer& layer : policy.layers) {
    crc = crc_floats(crc, layer.weights);
    crc = crc_floats(crc, layer.biases);
  }
  return crc;
}

CompiledPolicy::CompiledPolicy(const PolicyDescription& policy)
    : run_id_(policy.run_id),
      policy_version_(policy.policy_version),
      training_step_(policy.training_step),
      action_history_rate_hz_(policy.action_history_rate_hz),
      position_clip_(static_cast<float>(policy.position_offset_clip_m)),
      velocity_clip_(static_cast<float>(policy.velocity_offset_clip_mps)) {
  std::size_t total = 0;
  for (const Layer& layer : policy.layers) total += layer.weights.size() + layer.biases.size();
  parameters_.resize(total);
  std::size_t offset = 0;
  for (const Layer& layer : policy.layers) {
    CompiledLayer c{layer.input_size, layer.output_size, layer.activation, offset, offset + layer.weights.size()};
    // Row-major [out x in] in, [in x out] stored: column i of W at weights_offset + i * out.
    for (std::uint32_t o = 0; o < layer.output_size; ++o)
      for (std::uint32_t i = 0; i < layer.input_size; ++i)
        parameters_[c.weights_offset + std::size_t{i} * layer.output_size + o] =
            layer.weights[std::size_t{o} * layer.input_size + i];
    std::copy(layer.biases.begin(), layer.biases.end(), parameters_.begin() + static_cast<std::ptrdiff_t>(c.biases_offset));
    offset = c.biases_offset + layer.biases.size();
    layers_.push_back(c);
  }
}

void CompiledPolicy::forward(const float* observation, float* action, Workspace& workspace) const {
  const float* x = observation;
  float* buffers[2] = {workspace.a.data(), workspace.b.data()};
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const CompiledLayer& L = layers_[l];
    float* __restrict y = l + 1 == layers_.size() ? action : buffers[l % 2];
    const float* __restrict W = parameters_.data() + L.weights_offset;
    const float* __restrict b = parameters_.data() + L.biases_offset;
    const std::uint32_t out = L.output_size;
    // y = b + sum_i W[:, i] x_i, input by input: each output's sum runs over the inputs in
    // order, so the result is the same on every call, and the loop over outputs vectorizes.
    // Blocks of 16 outputs keep their sums in registers across the inputs.
    std::uint32_t o0 = 0;
    for (; o0 + 16 <= out; o0 += 16) {
      float sum[16];
      for (int k = 0; k < 16; ++k) sum[k] = b[o0 + k];
      for (std::uint32_t i = 0; i < L.input_size; ++i) {
        const float xi = x[i];
        const float* __restrict column = W + std::size_t{i} * out + o0;
        for (int k = 0; k < 16; ++k) sum[k] += column[k] * xi;
      }
      for (int k = 0; k < 16; ++k) y[o0 + k] = sum[k];
    }
    for (std::uint32_t o = o0; o < out; ++o) y[o] = b[o];
    if (o0 < out) {
      for (std::uint32_t i = 0; i < L.input_size; ++i) {
        const float xi = x[i];
        const float* __restrict column = W + std::size_t{i} * out;
        for (std::uint32_t o = o0; o < out; ++o) y[o] += column[o] * xi;
      }
    }
    switch (L.activation) {
      case kActivationTanh:
        for (std::uint32_t o = 0; o < out; ++o) y[o] = std::tanh(y[o]);
        break;
      case kActivationFastTanh:
        // rl-tools fast_tanh, as l2f::nn::Activation::kFastTanh.
        for (std::uint32_t o = 0; o < out; ++o) {
          const float z = std::clamp(y[o], -3.f, 3.f);
          y[o] = z * (27.f + z * z) / (27.f + 9.f * z * z);
        }
        break;
      case kActivationRelu:
        for (std::uint32_t o = 0; o < out; ++o) y[o] = std::max(y[o], 0.f);
        break;
      default: break;
    }
    x = y;
  }
}

}  // namespace l2f::follower
