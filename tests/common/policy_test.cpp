// Policy snapshots (common/include/l2f/policy.hpp): CRC-32 against the standard check value and a
// bit-at-a-time reference at every short length, alignment and split, the canonical bytes, build /
// verify / save / load round trip, the inference helper, and rejection of corrupt and truncated
// snapshots with a clear error.
#include "../support/error_of.hpp"
#include "../support/file_bytes.hpp"
#include "../support/scratch_directory.hpp"
#include "l2f/policy.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "l2f/environment.hpp"

namespace l2f::policy {
namespace {

nn::Mlp<float> paper_actor(std::uint64_t seed) {
  nn::Mlp<float> actor(layout::kActorObservationSize,
                       {{64, nn::Activation::kTanh}, {64, nn::Activation::kTanh}, {4, nn::Activation::kTanh}});
  Rng rng(seed);
  actor.initialize(rng);
  return actor;
}

SnapshotInfo info() {
  SnapshotInfo i;
  i.run_id = "test-run";
  i.policy_version = 7;
  i.training_step = 123456;
  i.environment_hash = 0x1234567890abcdefULL;
  i.hover_throttle = 0.664417;
  return i;
}

std::string temp_path(const std::string& name) {
  const std::string dir = test::scratch_directory("l2f_policy_test");
  return dir + "/" + name;
}

using test::read_bytes;
using test::write_bytes;

// The message of the SnapshotError `f` throws, or "".
template <typename F>
std::string error_of(F&& f) {
  return test::error_of<SnapshotError>(std::forward<F>(f));
}

TEST(Crc32, StandardCheckValueAndContinuation) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32(check.data(), check.size()), 0xCBF43926u) << "the CRC-32/ISO-HDLC check value";
  EXPECT_EQ(crc32(nullptr, 0), 0u);
  const std::string long_text(1000, 'x');
  const std::uint32_t whole = crc32(long_text.data(), long_text.size());
  const std::uint32_t part = crc32(long_text.data() + 333, long_text.size() - 333, crc32(long_text.data(), 333));
  EXPECT_EQ(part, whole) << "continuing a CRC over split data";
  // Bytewise reference (no slicing) on varied data.
  std::string data;
  for (int i = 0; i < 517; ++i) data.push_back(static_cast<char>((i * 131 + 7) & 0xFF));
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : data) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  }
  EXPECT_EQ(crc32(data.data(), data.size()), ~c) << "slicing-by-8 vs bit-at-a-time";
}

// CRC-32 by its definition, one bit at a time, continuing from `crc` like crc32().
std::uint32_t bitwise_crc32(const unsigned char* p, std::size_t bytes, std::uint32_t crc = 0) {
  std::uint32_t c = ~crc;
  for (std::size_t i = 0; i < bytes; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  }
  return ~c;
}

// `bytes` of xorshift noise: no period a wrong fold constant could hide in.
std::vector<unsigned char> noise(std::size_t bytes, std::uint64_t seed) {
  std::vector<unsigned char> out(bytes);
  for (auto& b : out) {
    seed ^= seed << 13;
    seed ^= seed >> 7;
    seed ^= seed << 17;
    b = static_cast<unsigned char>(seed >> 56);
  }
  return out;
}

std::string hex(std::uint32_t v) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%08x", v);
  return text;
}

// `data` copied to `offset` bytes past a 64-byte boundary, so that every misalignment of the 16-byte loads of
// the carry-less fold is tried, whatever alignment the allocator gives.
class Placed {
 public:
  Placed(const std::vector<unsigned char>& data, std::size_t offset) : storage_(data.size() + 64 + offset) {
    const auto address = reinterpret_cast<std::uintptr_t>(storage_.data());
    start_ = storage_.data() + ((64 - address % 64) % 64) + offset;
    if (!data.empty()) std::memcpy(start_, data.data(), data.size());
  }
  const unsigned char* data() const { return start_; }

 private:
  std::vector<unsigned char> storage_;
  unsigned char* start_;
};

// From 64 bytes on, crc32() folds 64-byte blocks, then 16-byte ones, with PCLMULQDQ where the CPU has it (every
// x86-64 test machine here) and leaves the last 0..15 bytes to the table; shorter buffers are all table.
TEST(Crc32, FoldedMatchesBitwiseAtEveryShortLengthAndOffset) {
  constexpr std::size_t kMaxLength = 300;
  const std::vector<unsigned char> data = noise(kMaxLength, 0x9E3779B97F4A7C15ULL);
  std::vector<std::uint32_t> expected(kMaxLength + 1, 0);
  for (std::size_t n = 1; n <= kMaxLength; ++n) expected[n] = bitwise_crc32(&data[n - 1], 1, expected[n - 1]);
  for (std::size_t offset = 0; offset < 16; ++offset) {
    const Placed placed(data, offset);
    for (std::size_t n = 0; n <= kMaxLength; ++n) {
      const std::uint32_t got = crc32(placed.data(), n);
      ASSERT_EQ(got, expected[n]) << "length " << n << " at offset " << offset << ": crc32 " << hex(got)
                                  << ", bitwise " << hex(expected[n]);
    }
  }
}

TEST(Crc32, FoldedMatchesBitwiseOnLargeBuffersAtEveryOffset) {
  for (const std::size_t n : {std::size_t{1023}, std::size_t{4096}, std::size_t{65536 + 13}, std::size_t{55'349},
                              std::size_t{(1 << 20) + 7}}) {
    const std::vector<unsigned char> data = noise(n, n);
    const std::uint32_t expected = bitwise_crc32(data.data(), n);
    for (std::size_t offset = 0; offset < 16; ++offset) {
      const std::uint32_t got = crc32(Placed(data, offset).data(), n);
      ASSERT_EQ(got, expected) << "length " << n << " at offset " << offset << ": crc32 " << hex(got) << ", bitwise "
                               << hex(expected);
    }
  }
}

TEST(Crc32, ContinuationAcrossEverySplitOfTheBlocks) {
  // Every split point of 700 bytes: parts that end inside, on and just past a 64-byte or 16-byte block, and
  // parts of 0..63 bytes that the table does alone, each continuing the other's register.
  const std::vector<unsigned char> data = noise(700, 42);
  const std::uint32_t whole = bitwise_crc32(data.data(), data.size());
  for (std::size_t offset : {std::size_t{0}, std::size_t{5}}) {
    const Placed placed(data, offset);
    for (std::size_t split = 0; split <= data.size(); ++split) {
      const std::uint32_t first = crc32(placed.data(), split);
      const std::uint32_t got = crc32(placed.data() + split, data.size() - split, first);
      ASSERT_EQ(got, whole) << "700 bytes at offset " << offset << " split after " << split << ": crc32 "
                            << hex(got) << ", bitwise " << hex(whole);
    }
  }
  // Three parts of a large buffer, the middle one long enough for the 64-byte loop.
  const std::vector<unsigned char> large = noise((1 << 20) + 7, 7);
  const std::uint32_t large_whole = bitwise_crc32(large.data(), large.size());
  for (const auto& [a, b] : {std::pair<std::size_t, std::size_t>{1, 65}, std::pair<std::size_t, std::size_t>{63, 4096},
                             std::pair<std::size_t, std::size_t>{100, 65536 + 13},
                             std::pair<std::size_t, std::size_t>{4095, (1 << 20) - 3}}) {
    std::uint32_t got = crc32(large.data(), a);
    got = crc32(large.data() + a, b - a, got);
    got = crc32(large.data() + b, large.size() - b, got);
    ASSERT_EQ(got, large_whole) << large.size() << " bytes split after " << a << " and " << b << ": crc32 "
                                << hex(got) << ", bitwise " << hex(large_whole);
  }
}

TEST(Snapshot, CanonicalBytesFollowTheProtoComment) {
  nn::Mlp<float> net(2, {{3, nn::Activation::kRelu}, {1, nn::Activation::kIdentity}});
  for (Eigen::Index i = 0; i < net.parameter_count(); ++i) net.parameters()[i] = float(i) + 0.5f;
  SnapshotInfo i = info();
  i.action_history_length = 0;
  const PolicySnapshot s = build_snapshot(net, i);
  const std::string bytes = canonical_bytes(s);
  ASSERT_EQ(bytes.size(), 4u + 2 * 12 + 4u * (6 + 3 + 3 + 1));
  auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= std::uint32_t(static_cast<unsigned char>(bytes[at + k])) << (8 * k);
    return v;
  };
  EXPECT_EQ(u32(0), 2u) << "layer count";
  EXPECT_EQ(u32(4), 2u) << "layer 0 input";
  EXPECT_EQ(u32(8), 3u) << "layer 0 output";
  EXPECT_EQ(u32(12), 2u) << "layer 0 activation RELU";
  EXPECT_EQ(u32(24), 3u) << "layer 1 activation IDENTITY";
  // Layer 0 W is column-major in the network (W(r, c) at c * 3 + r); the snapshot is row-major.
  float first_weights[6];
  std::memcpy(first_weights, bytes.data() + 28, sizeof first_weights);
  EXPECT_EQ(first_weights[0], net.weights(0)(0, 0));
  EXPECT_EQ(first_weights[1], net.weights(0)(0, 1)) << "row-major: W(0, 1) second";
  EXPECT_EQ(first_weights[2], net.weights(0)(1, 0));
  EXPECT_EQ(s.checksum_crc32(), crc32(bytes.data(), bytes.size()));
}

TEST(Snapshot, BuildVerifySaveLoadRoundTripAndInference) {
  const nn::Mlp<float> actor = paper_actor(1);
  const PolicySnapshot s = build_snapshot(actor, info());
  EXPECT_NO_THROW(verify_snapshot(s));
  const std::string bytes = canonical_bytes(s);
  EXPECT_EQ(compute_checksum(s), crc32(bytes.data(), bytes.size())) << "checksum without the canonical bytes";
  const nn::Mlp<float> verified = verified_network(s);
  ASSERT_EQ(verified.parameter_count(), actor.parameter_count());
  EXPECT_EQ((verified.parameters() - actor.parameters()).cwiseAbs().maxCoeff(), 0.0f)
      << "the network verified_network() checked is the snapshot's actor";
  EXPECT_EQ(s.format_version(), kFormatVersion);
  EXPECT_EQ(s.layers_size(), 3);
  EXPECT_EQ(s.observation_size(), 146u);
  EXPECT_EQ(s.observation_layout(), layout::kActorObservationLayoutName);
  EXPECT_EQ(s.action_size(), 4u);
  EXPECT_EQ(s.test_observation_size(), 146);
  EXPECT_EQ(s.policy_version(), 7u);
  EXPECT_EQ(s.training_step(), 123456u);
  const std::string path = temp_path("policy.pb");
  save_snapshot(s, path);
  const PolicySnapshot loaded = load_snapshot(path);
  EXPECT_EQ(loaded.SerializeAsString(), s.SerializeAsString()) << "loaded snapshot equals the saved one";
  const nn::Mlp<float> net = network_from_snapshot(loaded);
  ASSERT_TRUE(net.same_architecture(actor));
  EXPECT_EQ(net.parameters(), actor.parameters()) << "row-major round trip of every weight";
  PolicyRunner runner(loaded);
  const std::vector<float> obs = test_observation(146);
  float action[4];
  runner.act(obs.data(), action);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(action[i], s.test_action(i)) << "action " << i;
  Eigen::MatrixXf batch(146, 3), actions(4, 3);
  for (int c = 0; c < 3; ++c) batch.col(c) = Eigen::Map<const Eigen::VectorXf>(obs.data(), 146) * float(c);
  runner(batch, actions);
  nn::MlpWorkspace<float> ws;
  EXPECT_LT((actions - actor.forward(batch, ws)).cwiseAbs().maxCoeff(), 1e-6f) << "batch inference";
}

TEST(Snapshot, CorruptedContentIsRejectedWithTheReason) {
  const PolicySnapshot good = build_snapshot(paper_actor(2), info());
  PolicySnapshot s = good;
  s.mutable_layers(1)->set_weights(17, s.layers(1).weights(17) + 1e-3f);
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("checksum mismatch"), std::string::npos)
      << error_of([&] { verify_snapshot(s); });
  s = good;
  s.mutable_layers(2)->set_activation(IDENTITY);
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("checksum"), std::string::npos) << "activation changed";
  s = good;
  s.set_test_action(2, s.test_action(2) + 0.01f);
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("test action 2"), std::string::npos)
      << error_of([&] { verify_snapshot(s); });
  s = good;
  s.set_format_version(2);
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("format version 2"), std::string::npos);
  s = good;
  s.mutable_layers(0)->mutable_biases()->RemoveLast();
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("biases"), std::string::npos);
  s = good;
  s.mutable_layers(1)->set_input_size(63);
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("input size"), std::string::npos);
  s = good;
  s.set_observation_size(145);
  EXPECT_FALSE(error_of([&] { verify_snapshot(s); }).empty());
  s = good;
  s.mutable_layers(0)->set_weights(3, std::nanf(""));
  s.set_checksum_crc32(compute_checksum(s));
  EXPECT_NE(error_of([&] { verify_snapshot(s); }).find("non-finite"), std::string::npos);
}

TEST(Snapshot, TruncatedAndGarbageFilesAreRejected) {
  const PolicySnapshot s = build_snapshot(paper_actor(3), info());
  const std::string path = temp_path("full.pb"), cut = temp_path("cut.pb");
  save_snapshot(s, path);
  const std::string bytes = read_bytes(path);
  int rejected = 0, tried = 0;
  for (std::size_t length = 0; length < bytes.size(); length += 61) {
    write_bytes(cut, bytes.substr(0, length));
    ++tried;
    const std::string error = error_of([&] { load_snapshot(cut); });
    EXPECT_FALSE(error.empty()) << "a file cut to " << length << " of " << bytes.size() << " bytes was accepted";
    rejected += !error.empty();
  }
  EXPECT_EQ(rejected, tried);
  // Flipping any byte of the weights region is caught by the checksum or the parser.
  for (std::size_t at = 100; at < bytes.size() - 2000; at += 997) {
    std::string flipped = bytes;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x5A);
    write_bytes(cut, flipped);
    EXPECT_FALSE(error_of([&] { load_snapshot(cut); }).empty()) << "byte " << at << " flipped was accepted";
  }
  write_bytes(cut, "this is not a policy");
  EXPECT_FALSE(error_of([&] { load_snapshot(cut); }).empty());
  const std::string missing = error_of([&] { load_snapshot(temp_path("does-not-exist.pb")); });
  EXPECT_NE(missing.find("cannot open"), std::string::npos) << missing;
}

}  // namespace
}  // namespace l2f::policy
