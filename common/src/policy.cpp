// Policy snapshots (common/include/l2f/policy.hpp, common/proto/policy.proto).
#include "l2f/policy.hpp"

#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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

#if defined(__x86_64__)
// CRC-32 by folding with carry-less multiplication, after V. Gopal, E. Ozturk, J. Guilford et al., "Fast CRC
// Computation for Generic Polynomials Using PCLMULQDQ Instruction" (Intel white paper, 2009). The table above
// does 8 bytes per step through one dependency chain; this keeps four independent 128-bit remainders and
// folds each 64 bytes further on with two multiplications, about 5x the table's throughput.
//
// The bit-reflected convention throughout: bit i of a w-bit lane is the coefficient of x^(w-1-i), so byte 0's
// bit 0 is the message's highest power. A 33-bit constant k = reflect32(x^n mod P) << 1 in the low bits of a
// 64-bit operand stands for (x^n mod P) * x^31, and a reflected 64 x 64 product carries one more factor x, so
// clmul(a, k) of a 64-bit lane a is congruent to a * x^(n+32). The constants are the paper's for P = 0x104C11DB7.
constexpr long long kFold512Low = 0x154442bd4;   // k1 = x^(512+32) mod P, for the low (higher-degree) half
constexpr long long kFold512High = 0x1c6e41596;  // k2 = x^(512-32) mod P, for the high half
constexpr long long kFold128Low = 0x1751997d0;   // k3 = x^(128+32) mod P
constexpr long long kFold128High = 0x0ccaa009e;  // k4 = x^(128-32) = x^96 mod P, also the 128 -> 96 step
constexpr long long kFold64 = 0x163cd6124;       // k5 = x^64 mod P, the 96 -> 64 step
constexpr long long kPolynomial = 0x1db710641;   // P' = P itself, reflected over 33 bits
constexpr long long kBarrettMu = 0x1f7011641;    // mu = floor(x^64 / P), reflected over 33 bits

// `x` times x^N (N = 512 or 128 by the pair `k`) as a 128-bit value congruent modulo P, plus the 16 bytes
// N bits further on, whose coefficients are at the same powers of x.
__attribute__((target("pclmul,sse4.1"))) inline __m128i fold(__m128i x, __m128i k, __m128i next) {
  return _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x, k, 0x00), _mm_clmulepi64_si128(x, k, 0x11)), next);
}

__attribute__((target("pclmul,sse4.1"))) inline __m128i load16(const unsigned char* p) {
  return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
}

// The running CRC register (before the final inversion) after `c` and `bytes` more bytes at `p`; `bytes` is at
// least 64 and a multiple of 16, the caller's table does the rest.
__attribute__((target("pclmul,sse4.1"))) std::uint32_t crc32_folded(const unsigned char* p, std::size_t bytes,
                                                                    std::uint32_t c) {
  // A CRC register continuing from c is the plain remainder of the message whose first 32 bits have c xored in.
  __m128i x0 = _mm_xor_si128(load16(p), _mm_cvtsi32_si128(static_cast<int>(c)));
  __m128i x1 = load16(p + 16);
  __m128i x2 = load16(p + 32);
  __m128i x3 = load16(p + 48);
  p += 64;
  bytes -= 64;
  const __m128i k512 = _mm_set_epi64x(kFold512High, kFold512Low);
  for (; bytes >= 64; p += 64, bytes -= 64) {
    x0 = fold(x0, k512, load16(p));
    x1 = fold(x1, k512, load16(p + 16));
    x2 = fold(x2, k512, load16(p + 32));
    x3 = fold(x3, k512, load16(p + 48));
  }
  const __m128i k128 = _mm_set_epi64x(kFold128High, kFold128Low);
  x1 = fold(x0, k128, x1);
  x2 = fold(x1, k128, x2);
  x3 = fold(x2, k128, x3);
  for (; bytes >= 16; p += 16, bytes -= 16) x3 = fold(x3, k128, load16(p));

  // The remainder R of x3 * x^32 is the CRC. Each step below keeps a value congruent to x3 * x^s for a growing
  // s, which multiplication by x^-s undoes at the end since x is invertible modulo P.
  const __m128i low32 = _mm_set_epi32(0, 0, 0, -1);
  // 128 -> 96 bits: the low half's powers x^127..x^64 brought down by x^96 mod P, the high half moved up by
  // x^64 with the byte shift; the sum is congruent to x3 * x^64.
  __m128i v = _mm_xor_si128(_mm_clmulepi64_si128(x3, k128, 0x10), _mm_srli_si128(x3, 8));
  // 96 -> 64 bits: the top 32 coefficients brought down by x^64 mod P, the rest moved up by x^32; now v is
  // congruent to x3 * x^96 and is W * x^64 for a 64-bit W, so R = W mod P.
  v = _mm_xor_si128(_mm_clmulepi64_si128(_mm_and_si128(v, low32), _mm_cvtsi64_si128(kFold64), 0x00),
                    _mm_srli_si128(v, 4));
  // Barrett: the quotient q of W / P is the top 32 coefficients of (W's top 32) * mu, and W - q * P is R,
  // which lands in bits 32..63.
  const __m128i barrett = _mm_set_epi64x(kBarrettMu, kPolynomial);
  const __m128i q = _mm_and_si128(_mm_clmulepi64_si128(_mm_and_si128(v, low32), barrett, 0x10), low32);
  v = _mm_xor_si128(v, _mm_clmulepi64_si128(q, barrett, 0x00));
  return static_cast<std::uint32_t>(_mm_extract_epi32(v, 1));
}

// Whether this CPU has PCLMULQDQ (and SSE4.1, for the extract): the build need not be -march=native.
bool cpu_has_pclmul() {
  static const bool has = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  }();
  return has;
}
#endif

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
#if defined(__x86_64__)
  // Under one 64-byte block the table is about as fast; it also does the 0..15 bytes past the last 16-byte one.
  if (bytes >= 64 && cpu_has_pclmul()) {
    const std::size_t folded = bytes & ~std::size_t{15};
    c = crc32_folded(p, folded, c);
    p += folded;
    bytes -= folded;
  }
#endif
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
