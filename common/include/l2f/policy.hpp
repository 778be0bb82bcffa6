// Policy snapshots (common/proto/policy.proto): built from the actor network, verified by
// checksum, format version, sizes and the embedded test vector, saved and loaded as files, and
// run for inference by actors, the evaluator and flight-controller followers.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "l2f/nn/mlp.hpp"
#include "policy.pb.h"

namespace l2f::policy {

// A snapshot that must not be flown: the message says what is wrong with it (and the file).
class SnapshotError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The format_version this code writes and the only one it accepts.
inline constexpr std::uint32_t kFormatVersion = 1;
// Largest |recomputed - embedded| test-action difference accepted by verify_snapshot(): loose
// enough for another machine's float rounding, far below what a wrong weight causes.
inline constexpr float kTestActionTolerance = 1e-4f;

// CRC-32 of IEEE 802.3 (reflected polynomial 0xEDB88320, init and xorout 0xFFFFFFFF), the one
// of zlib and Ethernet; `crc` continues from a previous call's result (0 to start).
std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc = 0);

// The canonical bytes of policy.proto's checksum comment: uint32 LE layer count; per layer
// uint32 LE input_size, output_size, activation; then per layer the float32 LE weights
// (row-major [output x input]) followed by the biases.
std::string canonical_bytes(const PolicySnapshot& snapshot);
std::uint32_t compute_checksum(const PolicySnapshot& snapshot);

// What a snapshot says besides the network.
struct SnapshotInfo {
  std::string run_id;
  std::uint64_t policy_version = 0;
  std::uint64_t training_step = 0;
  std::uint64_t environment_hash = 0;
  double hover_throttle = 0;
  std::uint32_t action_history_length = 32;
  double action_history_rate_hz = 100;
};

// The fixed test observation of a layout of `observation_size` values: a plausible state near
// hover (p, R of a small rotation, v, w) and a varied action history, the same everywhere.
std::vector<float> test_observation(int observation_size);

// Everything filled in: layers (row-major weights), layout, action meaning, the test vector
// computed by `actor`, and the checksum.
PolicySnapshot build_snapshot(const nn::Mlp<float>& actor, const SnapshotInfo& info);

// Throws SnapshotError naming the first problem: unknown format version, missing fields (a
// truncated message), inconsistent sizes, non-finite weights, checksum mismatch, or a test
// action the network does not reproduce.
void verify_snapshot(const PolicySnapshot& snapshot);
// verify_snapshot(), returning the network it checked (built once for both).
nn::Mlp<float> verified_network(const PolicySnapshot& snapshot);

// The actor network of a snapshot (structure checked, not the checksum: call verify first).
nn::Mlp<float> network_from_snapshot(const PolicySnapshot& snapshot);

// Writes atomically and durably (l2f/file_io.hpp); throws SnapshotError on I/O failure.
void save_snapshot(const PolicySnapshot& snapshot, const std::string& path);
// Reads, parses and verifies; a missing, truncated or corrupt file throws SnapshotError.
PolicySnapshot load_snapshot(const std::string& path);

// Runs a verified snapshot's actor: one observation at a time or a batch as columns (the shape
// of l2f::BatchPolicy). Deterministic; not thread-safe (one workspace).
class PolicyRunner {
 public:
  // Verifies the snapshot first (SnapshotError).
  explicit PolicyRunner(const PolicySnapshot& snapshot);
  void act(const float* observation, float* action);
  void operator()(const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions);
  const nn::Mlp<float>& network() const { return network_; }
  int observation_size() const { return network_.input_size(); }
  std::uint64_t policy_version() const { return policy_version_; }
  std::uint64_t training_step() const { return training_step_; }

 private:
  nn::Mlp<float> network_;
  nn::MlpWorkspace<float> workspace_;
  std::uint64_t policy_version_ = 0;
  std::uint64_t training_step_ = 0;
};

}  // namespace l2f::policy
