// Policy snapshots (common/include/l2f/policy.hpp, common/proto/policy.proto).
#include "l2f/policy.hpp"

#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "l2f/file_io.hpp"
#include "l2f/environment.hpp"
#include "l2f/quadrotor.hpp"

namespace l2f::policy {
namespace {

// Slicing-by-8 tables of the reflected IEEE polynomial, built at compile time.
constexpr std::array<std::array<std::uint32_t, 256>, 8> make_crc_tables() {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[0][i] = c;
  }
  for (std::uint32_t i = 0; i < 256; ++i)
    for (std::size_t s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFF];
  return t;
}
constexpr auto kCrcTables = make_crc_tables();

void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
void put_f32(std::string& out, float f) { put_u32(out, std::bit_cast<std::uint32_t>(f)); }

// The canonical bytes' header (layer count, then per layer its sizes and activation), with room
// for `float_count` floats after it.
std::string canonical_header(const PolicySnapshot& s, std::size_t float_count) {
  std::string out;
  out.reserve(4 + 12 * static_cast<std::size_t>(s.layers_size()) + 4 * float_count);
  put_u32(out, static_cast<std::uint32_t>(s.layers_size()));
  for (const auto& layer : s.layers()) {
    put_u32(out, layer.input_size());
    put_u32(out, layer.output_size());
    put_u32(out, static_cast<std::uint32_t>(layer.activation()));
  }
  return out;
}

std::string layer_name(int l) { return "layer " + std::to_string(l); }

using RowMajorMap = Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
using ConstRowMajorMap = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

}  // namespace

std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t c = ~crc;
  while (bytes >= 8) {
    const std::uint32_t lo = c ^ (std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 |
                                  std::uint32_t(p[3]) << 24);
    const std::uint32_t hi = std::uint32_t(p[4]) | std::uint32_t(p[5]) << 8 | std::uint32_t(p[6]) << 16 |
                             std::uint32_t(p[7]) << 24;
    c = kCrcTables[7][lo & 0xFF] ^ kCrcTables[6][(lo >> 8) & 0xFF] ^ kCrcTables[5][(lo >> 16) & 0xFF] ^
        kCrcTables[4][lo >> 24] ^ kCrcTables[3][hi & 0xFF] ^ kCrcTables[2][(hi >> 8) & 0xFF] ^
        kCrcTables[1][(hi >> 16) & 0xFF] ^ kCrcTables[0][hi >> 24];
    p += 8;
    bytes -= 8;
  }
  while (bytes-- > 0) c = kCrcTables[0][(c ^ *p++) & 0xFF] ^ (c >> 8);
  return ~c;
}

std::string canonical_bytes(const PolicySnapshot& s) {
  std::size_t floats = 0;
  for (const auto& layer : s.layers()) floats += static_cast<std::size_t>(layer.weights_size() + layer.biases_size());
  std::string out = canonical_header(s, floats);
  for (const auto& layer : s.layers()) {
    for (float w : layer.weights()) put_f32(out, w);
    for (float b : layer.biases()) put_f32(out, b);
  }
  return out;
}

std::uint32_t compute_checksum(const PolicySnapshot& s) {
  if constexpr (std::endian::native != std::endian::little) {
    const std::string bytes = canonical_bytes(s);
    return crc32(bytes.data(), bytes.size());
  } else {
    // The CRC of canonical_bytes() without building them: on a little-endian machine a
    // repeated float field's storage already is float32 LE. Every actor and evaluator checks
    // each of the ~1,000 snapshots of a paper run, and copying 55 kB byte by byte first was
    // most of that check's cost.
    const std::string header = canonical_header(s, 0);
    std::uint32_t crc = crc32(header.data(), header.size());
    for (const auto& layer : s.layers()) {
      crc = crc32(layer.weights().data(), sizeof(float) * static_cast<std::size_t>(layer.weights_size()), crc);
      crc = crc32(layer.biases().data(), sizeof(float) * static_cast<std::size_t>(layer.biases_size()), crc);
    }
    return crc;
  }
}

std::vector<float> test_observation(int observation_size) {
  std::vector<float> obs(static_cast<std::size_t>(std::max(observation_size, 0)));
  // A varied, bounded pattern everywhere (the action history part), then a state near hover.
  for (std::size_t i = 0; i < obs.size(); ++i)
    obs[i] = static_cast<float>(0.3 * std::sin(0.37 * double(i) + 0.5) + 0.1 * std::cos(1.3 * double(i)));
  if (observation_size >= layout::kActorStateSize) {
    const std::array<float, 3> p{0.12f, -0.07f, 0.05f}, v{0.3f, -0.2f, 0.1f}, w{0.6f, -0.4f, 0.2f};
    std::array<float, 4> q{0.98f, 0.1f, -0.12f, 0.08f};
    const float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (auto& c : q) c /= n;
    const auto R = rotation_matrix(q);
    for (int i = 0; i < 3; ++i) obs[static_cast<std::size_t>(layout::kPosition + i)] = p[static_cast<std::size_t>(i)];
    for (int i = 0; i < 9; ++i) obs[static_cast<std::size_t>(layout::kRotation + i)] = R[static_cast<std::size_t>(i)];
    for (int i = 0; i < 3; ++i)
      obs[static_cast<std::size_t>(layout::kLinearVelocity + i)] = v[static_cast<std::size_t>(i)];
    for (int i = 0; i < 3; ++i)
      obs[static_cast<std::size_t>(layout::kAngularVelocity + i)] = w[static_cast<std::size_t>(i)];
  }
  return obs;
}

PolicySnapshot build_snapshot(const nn::Mlp<float>& actor, const SnapshotInfo& info) {
  PolicySnapshot s;
  s.set_format_version(kFormatVersion);
  s.set_run_id(info.run_id);
  s.set_policy_version(info.policy_version);
  s.set_training_step(info.training_step);
  for (int l = 0; l < actor.layer_count(); ++l) {
    const auto& L = actor.layer(l);
    auto* layer = s.add_layers();
    layer->set_input_size(static_cast<std::uint32_t>(L.input_size));
    layer->set_output_size(static_cast<std::uint32_t>(L.output_size));
    layer->set_activation(static_cast<LayerActivation>(L.activation));
    // Row-major on the wire (policy.proto), column-major in the network: one transposing
    // block copy each way. Element by element through RepeatedField::Add it was about 70 us per
    // snapshot, two snapshots every 10 actor updates on the learner's update thread.
    const auto W = actor.weights(l);
    auto* weights = layer->mutable_weights();
    weights->Resize(static_cast<int>(W.size()), 0.0f);
    RowMajorMap(weights->mutable_data(), W.rows(), W.cols()) = W;
    const auto b = actor.biases(l);
    layer->mutable_biases()->Add(b.data(), b.data() + b.size());
  }
  s.set_observation_layout(info.action_history_length == layout::kDefaultHistoryLength
                               ? std::string(layout::kActorObservationLayoutName)
                               : "l2f.actor.p_R_v_w_history" + std::to_string(info.action_history_length) + ".v1");
  s.set_observation_size(static_cast<std::uint32_t>(actor.input_size()));
  s.set_action_size(static_cast<std::uint32_t>(actor.output_size()));
  s.set_action_meaning(
      "normalized motor command a in [-1, 1]; throttle u = (a + 1) / 2; thrust per rotor 0.15 u^2 N");
  s.set_motor_order(
      "R0 (+x, -y), R1 (-x, -y), R2 (-x, +y), R3 (+x, +y) in the body frame; yaw torque R0 -z, R1 +z, R2 -z, R3 +z");
  s.set_action_history_length(info.action_history_length);
  s.set_action_history_rate_hz(info.action_history_rate_hz);
  s.set_position_offset_clip_m(0.6);
  s.set_velocity_offset_clip_mps(2.0);
  const std::vector<float> obs = test_observation(actor.input_size());
  nn::MlpWorkspace<float> ws;
  const Eigen::MatrixXf action =
      actor.forward(Eigen::Map<const Eigen::MatrixXf>(obs.data(), actor.input_size(), 1), ws);
  for (float v : obs) s.add_test_observation(v);
  for (Eigen::Index i = 0; i < action.rows(); ++i) s.add_test_action(action(i, 0));
  s.set_environment_hash(info.environment_hash);
  s.set_hover_throttle(info.hover_throttle);
  s.set_checksum_crc32(compute_checksum(s));
  return s;
}

nn::Mlp<float> network_from_snapshot(const PolicySnapshot& s) {
  if (s.layers_size() == 0) throw SnapshotError("policy snapshot has no layers");
  std::vector<nn::LayerSpec> specs;
  std::uint32_t expected_input = s.layers(0).input_size();
  for (int l = 0; l < s.layers_size(); ++l) {
    const auto& layer = s.layers(l);
    if (!layer.has_input_size() || !layer.has_output_size() || !layer.has_activation())
      throw SnapshotError("policy snapshot " + layer_name(l) + " lacks its sizes or activation");
    if (layer.input_size() < 1 || layer.output_size() < 1 || layer.input_size() > 65536 ||
        layer.output_size() > 65536)
      throw SnapshotError("policy snapshot " + layer_name(l) + " has size " + std::to_string(layer.input_size()) +
                          " x " + std::to_string(layer.output_size()) + " outside [1, 65536]");
    if (layer.input_size() != expected_input)
      throw SnapshotError("policy snapshot " + layer_name(l) + " input size " + std::to_string(layer.input_size()) +
                          " != previous output size " + std::to_string(expected_input));
    const auto weights = std::size_t{layer.input_size()} * layer.output_size();
    if (static_cast<std::size_t>(layer.weights_size()) != weights)
      throw SnapshotError("policy snapshot " + layer_name(l) + " has " + std::to_string(layer.weights_size()) +
                          " weights, expected " + std::to_string(weights));
    if (static_cast<std::uint32_t>(layer.biases_size()) != layer.output_size())
      throw SnapshotError("policy snapshot " + layer_name(l) + " has " + std::to_string(layer.biases_size()) +
                          " biases, expected " + std::to_string(layer.output_size()));
    const int activation = static_cast<int>(layer.activation());
    if (activation < 0 || activation > 3)
      throw SnapshotError("policy snapshot " + layer_name(l) + " has unknown activation " + std::to_string(activation));
    specs.push_back({static_cast<int>(layer.output_size()), nn::activation_from_index(activation)});
    expected_input = layer.output_size();
  }
  nn::Mlp<float> net(static_cast<int>(s.layers(0).input_size()), specs);
  for (int l = 0; l < s.layers_size(); ++l) {
    const auto& layer = s.layers(l);
    auto W = net.weights(l);
    W = ConstRowMajorMap(layer.weights().data(), W.rows(), W.cols());
    net.biases(l) = Eigen::Map<const Eigen::VectorXf>(layer.biases().data(), layer.biases_size());
  }
  if (!net.parameters().allFinite()) throw SnapshotError("policy snapshot has non-finite weights");
  return net;
}

void verify_snapshot(const PolicySnapshot& snapshot) { static_cast<void>(verified_network(snapshot)); }

nn::Mlp<float> verified_network(const PolicySnapshot& s) {
  if (!s.has_format_version() || s.format_version() != kFormatVersion)
    throw SnapshotError("policy snapshot format version " +
                        (s.has_format_version() ? std::to_string(s.format_version()) : std::string("missing")) +
                        ", this code reads version " + std::to_string(kFormatVersion));
  // A message cut short loses its last fields: the ones written last must be there.
  for (const auto& [present, name] :
       {std::pair{s.has_checksum_crc32(), "checksum_crc32"}, std::pair{s.has_environment_hash(), "environment_hash"},
        std::pair{s.has_hover_throttle(), "hover_throttle"}, std::pair{s.has_observation_size(), "observation_size"},
        std::pair{s.has_observation_layout(), "observation_layout"}})
    if (!present) throw SnapshotError(std::string("policy snapshot lacks ") + name + " (truncated?)");
  nn::Mlp<float> net = network_from_snapshot(s);
  const std::uint32_t checksum = compute_checksum(s);
  if (checksum != s.checksum_crc32()) {
    char text[96];
    std::snprintf(text, sizeof text, "policy snapshot checksum mismatch: stored 0x%08x, computed 0x%08x",
                  s.checksum_crc32(), checksum);
    throw SnapshotError(text);
  }
  if (s.observation_size() != static_cast<std::uint32_t>(net.input_size()))
    throw SnapshotError("policy snapshot observation_size " + std::to_string(s.observation_size()) +
                        " != network input size " + std::to_string(net.input_size()));
  if (s.action_size() != static_cast<std::uint32_t>(net.output_size()))
    throw SnapshotError("policy snapshot action_size " + std::to_string(s.action_size()) +
                        " != network output size " + std::to_string(net.output_size()));
  if (s.observation_size() != static_cast<std::uint32_t>(layout::kActorStateSize) +
                                  static_cast<std::uint32_t>(layout::kActionSize) * s.action_history_length())
    throw SnapshotError("policy snapshot observation_size " + std::to_string(s.observation_size()) +
                        " does not match action_history_length " + std::to_string(s.action_history_length()));
  if (static_cast<std::uint32_t>(s.test_observation_size()) != s.observation_size() ||
      static_cast<std::uint32_t>(s.test_action_size()) != s.action_size())
    throw SnapshotError("policy snapshot test vector has " + std::to_string(s.test_observation_size()) + " + " +
                        std::to_string(s.test_action_size()) + " values, expected " +
                        std::to_string(s.observation_size()) + " + " + std::to_string(s.action_size()));
  Eigen::VectorXf obs(net.input_size());
  for (int i = 0; i < s.test_observation_size(); ++i) obs[i] = s.test_observation(i);
  nn::MlpWorkspace<float> ws;
  const Eigen::MatrixXf action = net.forward(obs, ws);
  for (int i = 0; i < s.test_action_size(); ++i) {
    const float expected = s.test_action(i);
    if (!(std::abs(action(i, 0) - expected) <= kTestActionTolerance))
      throw SnapshotError("policy snapshot test action " + std::to_string(i) + ": network gives " +
                          std::to_string(action(i, 0)) + ", snapshot says " + std::to_string(expected));
  }
  return net;
}

void save_snapshot(const PolicySnapshot& snapshot, const std::string& path) {
  std::string bytes;
  if (!snapshot.SerializeToString(&bytes)) throw SnapshotError("cannot serialize the policy snapshot for " + path);
  try {
    write_file_atomically(path, bytes);
  } catch (const AtomicWriteError& e) {
    throw SnapshotError(std::string("cannot save the policy snapshot: ") + e.what());
  }
}

PolicySnapshot load_snapshot(const std::string& path) {
  const auto read = read_file(path);
  if (!read) throw SnapshotError("cannot open policy snapshot " + path + ": " + std::strerror(errno));
  const std::string& bytes = *read;
  PolicySnapshot s;
  if (bytes.empty() || !s.ParseFromString(bytes))
    throw SnapshotError("policy snapshot " + path + " is not a valid PolicySnapshot message (" +
                        std::to_string(bytes.size()) + " bytes; truncated or corrupt)");
  try {
    verify_snapshot(s);
  } catch (const SnapshotError& e) {
    throw SnapshotError(path + ": " + e.what());
  }
  return s;
}

PolicyRunner::PolicyRunner(const PolicySnapshot& snapshot)
    : network_(verified_network(snapshot)),
      policy_version_(snapshot.policy_version()),
      training_step_(snapshot.training_step()) {}

void PolicyRunner::act(const float* observation, float* action) {
  const Eigen::Map<const Eigen::MatrixXf> input(observation, network_.input_size(), 1);
  const Eigen::MatrixXf& out = network_.forward(input, workspace_);
  for (Eigen::Index i = 0; i < out.rows(); ++i) action[i] = out(i, 0);
}

void PolicyRunner::operator()(const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions) {
  actions = network_.forward(observations, workspace_);
}

}  // namespace l2f::policy
