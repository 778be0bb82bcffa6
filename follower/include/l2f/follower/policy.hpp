// The policy snapshot as a flight stack holds it: a plain struct with the fields of
// common/proto/policy.proto (PolicySnapshot), its canonical-bytes CRC-32, and the compiled,
// immutable network the follower runs. Part of l2f::follower_core, which links neither
// Protobuf nor DDS (a flight controller links neither): nothing here may include a .pb.h or
// a DDS header.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace l2f::follower {

// Wire numbers of l2f.policy.LayerActivation (common/proto/policy.proto).
inline constexpr std::uint32_t kActivationTanh = 0;
inline constexpr std::uint32_t kActivationFastTanh = 1;
inline constexpr std::uint32_t kActivationRelu = 2;
inline constexpr std::uint32_t kActivationIdentity = 3;
const char* activation_name(std::uint32_t activation);

// One dense layer y = activation(W x + b), as policy.proto's DenseLayer.
struct Layer {
  std::uint32_t input_size = 0;
  std::uint32_t output_size = 0;
  // A wire number above; kept raw so that an unknown one can be named when it is rejected.
  std::uint32_t activation = kActivationTanh;
  // W row-major [output_size x input_size], float32.
  std::vector<float> weights;
  // b [output_size].
  std::vector<float> biases;
};

// Every field of policy.proto's PolicySnapshot a follower reads (defaults as there).
struct PolicyDescription {
  std::uint32_t format_version = 1;
  std::string run_id;
  std::uint64_t policy_version = 0;
  std::uint64_t training_step = 0;
  std::uint64_t environment_hash = 0;
  // Input layer first.
  std::vector<Layer> layers;
  std::string observation_layout;
  std::uint32_t observation_size = 0;
  std::uint32_t action_size = 4;
  std::uint32_t action_history_length = 32;
  double action_history_rate_hz = 100;
  double position_offset_clip_m = 0.6;
  double velocity_offset_clip_mps = 2.0;
  std::vector<float> test_observation;
  std::vector<float> test_action;
  std::uint32_t checksum_crc32 = 0;
  double hover_throttle = 0;
};

// CRC-32 of IEEE 802.3 (reflected polynomial 0xEDB88320, init and xorout 0xFFFFFFFF; zlib's);
// `crc` continues from a previous call's result (0 to start).
std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc = 0);

// CRC-32 over policy.proto's canonical bytes: uint32 LE layer count; per layer uint32 LE
// input_size, output_size, activation; then per layer the float32 LE weights (row-major)
// followed by the biases. Streams the bytes: no copy of the weights.
std::uint32_t compute_checksum(const PolicyDescription& policy);

// The architecture this controller flies (FACTS section 2 and 4): input 146 = 18 + 32 x 4, output
// 4 motors through a bounded (tanh or fast tanh) output layer, 1 to kMaxHiddenLayers hidden
// layers of at most kMaxWidth units, each with a known activation.
inline constexpr std::uint32_t kStateSize = 18;
inline constexpr std::uint32_t kActionSize = 4;
inline constexpr std::uint32_t kHistoryLength = 32;
inline constexpr std::uint32_t kObservationSize = kStateSize + kActionSize * kHistoryLength;  // 146
inline constexpr std::size_t kMaxHiddenLayers = 4;
inline constexpr std::uint32_t kMaxWidth = 256;
// The observation layout of FACTS section 2 (l2f::layout::kActorObservationLayoutName).
inline constexpr const char* kObservationLayout = "l2f.actor.p_R_v_w_history32.v1";
// The format_version of policy.proto this code reads.
inline constexpr std::uint32_t kFormatVersion = 1;

// A network that passed the architecture gate, its weights stored transposed ([input x
// output], so each input's column of W is contiguous and the product vectorizes without
// reordering any sum) in one buffer allocated at construction; immutable afterwards, so any
// number of threads may run it, each with its own Workspace.
class CompiledPolicy {
 public:
  // Scratch of one forward pass (two layers' outputs), on the caller's stack.
  struct Workspace {
    alignas(64) std::array<float, kMaxWidth> a{};
    alignas(64) std::array<float, kMaxWidth> b{};
  };

  // `policy` must have passed check_architecture() (follower.hpp); the network keeps a copy.
  explicit CompiledPolicy(const PolicyDescription& policy);

  // action[4] = network(observation[146]). Deterministic, allocates nothing.
  void forward(const float* observation, float* action, Workspace& workspace) const;

  const std::string& run_id() const { return run_id_; }
  std::uint64_t policy_version() const { return policy_version_; }
  std::uint64_t training_step() const { return training_step_; }
  double action_history_rate_hz() const { return action_history_rate_hz_; }
  float position_offset_clip_m() const { return position_clip_; }
  float velocity_offset_clip_mps() const { return velocity_clip_; }

 private:
  struct CompiledLayer {
    std::uint32_t input_size, output_size, activation;
    std::size_t weights_offset, biases_offset;
  };
  std::vector<CompiledLayer> layers_;
  std::vector<float> parameters_;
  std::string run_id_;
  std::uint64_t policy_version_ = 0;
  std::uint64_t training_step_ = 0;
  double action_history_rate_hz_ = 100;
  float position_clip_ = 0.6f;
  float velocity_clip_ = 2.0f;
};

}  // namespace l2f::follower
