// Checkpoints (learner/include/l2f/learner/checkpoint.hpp): TD3 state round trip, file round
// trip with the replay buffer streamed, periodic checkpoints keeping the newest few, atomic
// replacement, and rejection of corrupt and truncated files with a clear error.
#include "l2f/learner/checkpoint.hpp"

#include "../support/error_of.hpp"
#include "../support/scratch_directory.hpp"
#include "../support/synthetic_replay.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "l2f/environment.hpp"
#include "l2f/policy.hpp"

namespace l2f::learner {
namespace {

namespace fs = std::filesystem;

config::Td3Config small_config() {
  config::Td3Config td3;
  td3.mutable_actor()->set_hidden_width(16);
  td3.mutable_critic()->set_hidden_width(16);
  td3.set_batch_size(16);
  return td3;
}

ReplayBuffer synthetic_replay(std::size_t capacity, std::size_t steps, Rng& rng) {
  ReplayBuffer replay(capacity);
  test::add_synthetic_episodes(replay, steps, 37, test::EpisodeEnd::kTerminated, rng);
  return replay;
}

std::string temp_dir() {
  const std::string dir = test::scratch_directory("l2f_checkpoint_test");
  return dir;
}

using test::read_bytes;
using test::write_bytes;

// The message of the CheckpointError `f` throws, or "".
template <typename F>
std::string error_of(F&& f) {
  return test::error_of<CheckpointError>(std::forward<F>(f));
}

// A header with a trained TD3 in it.
checkpoint::CheckpointHeader header_of(const Td3& td3) {
  checkpoint::CheckpointHeader h;
  h.mutable_config()->mutable_td3()->CopyFrom(td3.config());
  save_td3(td3, h.mutable_td3());
  return h;
}

bool same_batch(const Batch& a, const Batch& b) {
  return a.actor_observation == b.actor_observation && a.critic_observation == b.critic_observation &&
         a.action == b.action && a.reward == b.reward && a.terminated == b.terminated &&
         a.next_actor_observation == b.next_actor_observation &&
         a.next_critic_observation == b.next_critic_observation;
}

TEST(Checkpoint, Td3StateRoundTripContinuesIdentically) {
  Rng rng(1);
  const ReplayBuffer replay = synthetic_replay(3000, 3000, rng);
  Td3 a(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 2, 2);
  for (int i = 0; i < 5; ++i) {
    a.update_critic(replay);
    a.update_actor(replay);
  }
  checkpoint::Td3State stored;
  save_td3(a, &stored);
  // A different seed: everything that matters must come from the checkpoint.
  Td3 b(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 99, 2);
  restore_td3(stored, b);
  EXPECT_EQ(b.critic_updates(), 5u);
  EXPECT_EQ(b.actor_optimizer().step_count(), 5u);
  for (int i = 0; i < 3; ++i) {
    a.update_critic(replay);
    b.update_critic(replay);
    a.update_actor_on_critic_batch();
    b.update_actor_on_critic_batch();
  }
  EXPECT_EQ(a.actor().parameters(), b.actor().parameters()) << "actor after 3 more updates";
  EXPECT_EQ(a.critic_target(1).parameters(), b.critic_target(1).parameters());
  EXPECT_EQ(a.critic_optimizer(0).second_moment(), b.critic_optimizer(0).second_moment());
  // The bits depend on the share count, not the threads: a 2-worker checkpoint resumes with one
  // worker exactly, and one of 3 shares is refused by a learner of 2.
  Td3 one_worker(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 99, 1);
  restore_td3(stored, one_worker);
  Td3 reference(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 99, 2);
  restore_td3(stored, reference);
  for (int i = 0; i < 3; ++i) {
    one_worker.update_critic(replay);
    reference.update_critic(replay);
    one_worker.update_actor(replay);
    reference.update_actor(replay);
  }
  EXPECT_EQ(one_worker.actor().parameters(), reference.actor().parameters())
      << "actor resumed with 1 worker from a 2-worker checkpoint, after 3 more updates";
  config::Td3Config three_shares = small_config();
  three_shares.set_update_shares(3);
  Td3 three(three_shares, layout::kActorObservationSize, layout::kCriticObservationSize, 2, 1);
  EXPECT_NE(error_of([&] { restore_td3(stored, three); }).find("2 minibatch shares, this learner has 3"),
            std::string::npos)
      << error_of([&] { restore_td3(stored, three); });
  config::Td3Config wider = small_config();
  wider.mutable_actor()->set_hidden_width(17);
  Td3 other(wider, layout::kActorObservationSize, layout::kCriticObservationSize, 2, 2);
  EXPECT_NE(error_of([&] { restore_td3(stored, other); }).find("architecture"), std::string::npos);
}

TEST(Checkpoint, FileRoundTripStreamsTheReplayBuffer) {
  Rng rng(3);
  const ReplayBuffer replay = synthetic_replay(5000, 7000, rng);  // wrapped around
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 4, 2);
  td3.update_critic(replay);
  const auto header = header_of(td3);
  const std::string path = temp_dir() + "/round.pb";
  write_checkpoint(path, header, &replay);
  ReplayBuffer restored(5000);
  const auto read = read_checkpoint(path, &restored);
  EXPECT_TRUE(read.has_replay());
  EXPECT_EQ(read.format_version(), kCheckpointFormatVersion);
  checkpoint::CheckpointHeader expected = header;
  expected.set_format_version(kCheckpointFormatVersion);
  expected.set_has_replay(true);
  EXPECT_EQ(read.SerializeAsString(), expected.SerializeAsString()) << "header round trip";
  EXPECT_EQ(restored.size(), replay.size());
  EXPECT_EQ(restored.sampleable(), replay.sampleable());
  Rng r1(5), r2(5);
  Batch b1, b2;
  replay.sample(64, r1, b1);
  restored.sample(64, r2, b2);
  EXPECT_TRUE(same_batch(b1, b2)) << "restored buffer samples what the original samples";

  // Without the replay buffer: the header alone, and a reader that wants one gets none.
  const std::string small = temp_dir() + "/no_replay.pb";
  write_checkpoint(small, header, nullptr, CheckpointWriteOptions{false});
  ReplayBuffer untouched(5000);
  EXPECT_FALSE(read_checkpoint(small, &untouched).has_replay());
  EXPECT_EQ(untouched.size(), 0u);
  EXPECT_LT(fs::file_size(small), fs::file_size(path) / 4);
  // A reader that does not want the buffer skips it.
  EXPECT_TRUE(read_checkpoint(path, nullptr).has_replay());
}

// An outsider reads a checkpoint with the shipped .proto files and the framing that
// checkpoint.proto documents: learner/tools/decode_checkpoint.py (python3-protobuf, protoc)
// reports what the learner stored, replay records included. Debian's python3, where
// deploy/setup.sh installs python3-protobuf.
TEST(Checkpoint, ShippedDecoderReadsEveryRecord) {
  Rng rng(3);
  const ReplayBuffer replay = synthetic_replay(5000, 7000, rng);
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 4, 2);
  const std::string path = temp_dir() + "/decoded.pb";
  write_checkpoint(path, header_of(td3), &replay, CheckpointWriteOptions{false});
  const std::string command = std::string("/usr/bin/python3 ") + L2F_SOURCE_DIR + "/learner/tools/decode_checkpoint.py " + path;
  FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buffer[4096];
  for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0;) out.append(buffer, n);
  ASSERT_EQ(::pclose(pipe), 0) << "decode_checkpoint.py failed: " << out;
  const auto json = nlohmann::json::parse(out);
  EXPECT_EQ(json["format_version"], kCheckpointFormatVersion);
  EXPECT_EQ(json["replay"]["size"], replay.size()) << out;
  EXPECT_EQ(json["replay"]["total_added"], replay.total_added());
  EXPECT_EQ(json["replay"]["sampleable"], replay.sampleable());
  EXPECT_EQ(json["replay"]["capacity"], 5000);
  EXPECT_EQ(json["replay"]["rejections"].size(), replay.rejections().as_map().size());
  EXPECT_EQ(json["td3"]["actor"]["parameters"], td3.actor().parameter_count());

  // A damaged replay record is named, not decoded.
  auto bytes = read_bytes(path);
  bytes[bytes.size() / 2] ^= 0x40;
  write_bytes(path, bytes);
  EXPECT_NE(std::system((command + " >/dev/null 2>&1").c_str()), 0) << "a flipped byte must fail the CRC";
}

TEST(Checkpoint, CorruptAndTruncatedFilesAreRejected) {
  Rng rng(6);
  const ReplayBuffer replay = synthetic_replay(2000, 2000, rng);
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 7, 1);
  const std::string dir = temp_dir();
  const std::string path = dir + "/good.pb", bad = dir + "/bad.pb";
  write_checkpoint(path, header_of(td3), &replay, CheckpointWriteOptions{false});
  const std::string bytes = read_bytes(path);
  ASSERT_GT(bytes.size(), 100000u);
  auto load = [&](const std::string& p) {
    ReplayBuffer r(2000);
    read_checkpoint(p, &r);
  };
  EXPECT_TRUE(error_of([&] { load(path); }).empty());
  // Cut anywhere: header, replay records, end record.
  for (std::size_t length : {std::size_t{0}, std::size_t{5}, std::size_t{20}, std::size_t{1000}, bytes.size() / 2,
                             bytes.size() - 30, bytes.size() - 1}) {
    write_bytes(bad, bytes.substr(0, length));
    const std::string error = error_of([&] { load(bad); });
    EXPECT_FALSE(error.empty()) << "cut to " << length << " of " << bytes.size() << " bytes was accepted";
    if (length >= 20) {
      EXPECT_NE(error.find("truncated"), std::string::npos) << error;
    }
  }
  // One flipped byte in the header, in the replay data and in the end record.
  for (std::size_t at : {std::size_t{40}, std::size_t{5000}, bytes.size() / 2, bytes.size() - 3}) {
    std::string flipped = bytes;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
    write_bytes(bad, flipped);
    const std::string error = error_of([&] { load(bad); });
    EXPECT_NE(error.find("corrupt"), std::string::npos) << "byte " << at << " flipped: '" << error << "'";
  }
  write_bytes(bad, bytes + "x");
  EXPECT_NE(error_of([&] { load(bad); }).find("after the end"), std::string::npos);
  write_bytes(bad, "L2FPOLICY and more");
  EXPECT_NE(error_of([&] { load(bad); }).find("not an l2f checkpoint"), std::string::npos);
  EXPECT_NE(error_of([&] { load(dir + "/missing.pb"); }).find("cannot open"), std::string::npos);
  // A buffer of another capacity refuses the stored one.
  ReplayBuffer other(1000);
  EXPECT_NE(error_of([&] { read_checkpoint(path, &other); }).find("replay"), std::string::npos);
}

TEST(Checkpoint, FailedWriteLeavesThePreviousFile) {
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 8, 1);
  const std::string dir = temp_dir();
  const std::string path = dir + "/atomic.pb";
  write_checkpoint(path, header_of(td3), nullptr, CheckpointWriteOptions{false});
  const std::string before = read_bytes(path);
  // The temporary file cannot be created where a directory of its name stands.
  fs::create_directories(path + ".tmp");
  td3.set_update_counts(5, 5);
  EXPECT_FALSE(error_of([&] { write_checkpoint(path, header_of(td3), nullptr); }).empty());
  EXPECT_EQ(read_bytes(path), before) << "the old checkpoint is intact";
  fs::remove_all(path + ".tmp");
  write_checkpoint(path, header_of(td3), nullptr);
  EXPECT_EQ(read_checkpoint(path, nullptr).td3().critic_updates(), 5u);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST(Checkpoint, PeriodicCheckpointsKeepTheNewest) {
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 9, 1);
  const std::string dir = temp_dir() + "/periodic";
  fs::remove_all(dir);
  for (std::uint64_t step : {100, 200, 300, 1000, 2000}) {
    td3.set_update_counts(step, 0);
    write_periodic_checkpoint(dir, step, 3, header_of(td3), nullptr, CheckpointWriteOptions{false});
  }
  const auto kept = list_periodic_checkpoints(dir);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_NE(kept[0].find("checkpoint-000000000300.pb"), std::string::npos) << kept[0];
  EXPECT_NE(kept[2].find("checkpoint-000000002000.pb"), std::string::npos) << kept[2];
  EXPECT_EQ(read_checkpoint(kept[2], nullptr).td3().critic_updates(), 2000u);
}

// A taken state is the buffer as it was: steps added afterwards are not in its file, which is
// byte for byte the file streamed from the buffer at that moment.
TEST(Checkpoint, ATakenStateWritesTheBufferAsItWasWhenTaken) {
  Rng rng(4);
  ReplayBuffer replay = synthetic_replay(8000, 5000, rng);
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 6, 1);
  td3.update_critic(replay);
  const std::string dir = temp_dir();
  write_checkpoint(dir + "/streamed.pb", header_of(td3), &replay, CheckpointWriteOptions{false});
  const CheckpointState state = take_checkpoint_state(header_of(td3), &replay);
  ASSERT_TRUE(state.replay.has_value());
  EXPECT_EQ(state.replay->size(), replay.size());
  EXPECT_LT(state.replay->memory_bytes(), replay.memory_bytes())
      << "the snapshot of a buffer at " << replay.size() << " of " << replay.capacity()
      << " steps holds the whole capacity";
  // The buffer goes on (it wraps and evicts), and the networks change.
  const std::size_t before = replay.size();
  ASSERT_EQ(test::add_synthetic_episodes(replay, 4000, 37, test::EpisodeEnd::kTerminated, rng, 1000), 4000u);
  ASSERT_EQ(replay.size(), replay.capacity()) << "the buffer did not fill up after the state was taken";
  td3.update_critic(replay);
  write_checkpoint(dir + "/taken.pb", state, CheckpointWriteOptions{false});
  EXPECT_TRUE(read_bytes(dir + "/taken.pb") == read_bytes(dir + "/streamed.pb"))
      << "the taken state's file differs from the file streamed when it was taken";
  // And it restores: the restored buffer holds the steps of that moment.
  ReplayBuffer restored(replay.capacity(), replay.action_history_length());
  read_checkpoint(dir + "/taken.pb", &restored);
  EXPECT_EQ(restored.size(), before);
  // Non-finite state is refused before anything is copied.
  auto bad = header_of(td3);
  bad.mutable_td3()->mutable_actor()->set_parameters(0, std::nanf(""));
  EXPECT_NE(error_of([&] { take_checkpoint_state(bad, &replay); }).find("td3.actor.parameters[0]"), std::string::npos);
}

TEST(Checkpoint, BackgroundWriterWritesPrunesAndReportsFailures) {
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 11, 1);
  const std::string dir = temp_dir() + "/background";
  fs::remove_all(dir);
  {
    BackgroundCheckpointWriter writer;
    EXPECT_FALSE(writer.wait().has_value()) << "a writer with nothing in flight reported a write";
    for (std::uint64_t step : {100, 200, 300, 400}) {
      td3.set_update_counts(step, 0);
      writer.write_periodic(dir, step, 2, take_checkpoint_state(header_of(td3), nullptr), CheckpointWriteOptions{false});
    }
    const auto last = writer.wait();
    ASSERT_TRUE(last.has_value());
    EXPECT_NE(last->find("checkpoint-000000000400.pb"), std::string::npos) << *last;
    EXPECT_FALSE(writer.wait().has_value()) << "one write reported twice";
  }
  const auto kept = list_periodic_checkpoints(dir);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(read_checkpoint(kept[0], nullptr).td3().critic_updates(), 300u);
  EXPECT_EQ(read_checkpoint(kept[1], nullptr).td3().critic_updates(), 400u);

  // A write that fails (a directory stands where the temporary file goes) is reported by the
  // next wait, and the files before it stay.
  BackgroundCheckpointWriter writer;
  fs::create_directories(dir + "/checkpoint-000000000500.pb.tmp");
  td3.set_update_counts(500, 0);
  writer.write_periodic(dir, 500, 2, take_checkpoint_state(header_of(td3), nullptr), CheckpointWriteOptions{false});
  EXPECT_NE(error_of([&] { writer.wait(); }).find("checkpoint-000000000500.pb.tmp"), std::string::npos);
  EXPECT_EQ(list_periodic_checkpoints(dir), kept) << "a failed background write touched the kept checkpoints";
  fs::remove_all(dir + "/checkpoint-000000000500.pb.tmp");
  writer.write_periodic(dir, 500, 2, take_checkpoint_state(header_of(td3), nullptr), CheckpointWriteOptions{false});
  EXPECT_TRUE(writer.wait().has_value());
  EXPECT_EQ(read_checkpoint(list_periodic_checkpoints(dir).back(), nullptr).td3().critic_updates(), 500u);
}

// A checkpoint file framed by hand as checkpoint.proto documents it (magic, then
// [type][bytes][CRC-32][payload] records), so that even state write_checkpoint refuses can be
// put on disk with valid CRCs.
std::string hand_framed_checkpoint(const checkpoint::CheckpointHeader& header) {
  auto record = [](std::uint32_t type, const std::string& payload) {
    std::string out;
    auto put = [&](std::uint32_t v) {
      for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
    };
    put(type);
    put(static_cast<std::uint32_t>(payload.size()));
    put(policy::crc32(payload.data(), payload.size()));
    return out + payload;
  };
  checkpoint::CheckpointHeader h = header;
  h.set_format_version(kCheckpointFormatVersion);
  h.set_has_replay(false);
  checkpoint::CheckpointTrailer trailer;
  trailer.set_replay_bytes(0);
  trailer.set_replay_records(0);
  return std::string("L2FCKPT1") + record(1, h.SerializeAsString()) + record(3, trailer.SerializeAsString());
}

TEST(Checkpoint, NonFiniteStateIsRefusedNamingTheRecord) {
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 10, 1);
  const std::string dir = temp_dir();
  const std::string path = dir + "/nan.pb";
  auto header = header_of(td3);
  write_bytes(path, hand_framed_checkpoint(header));
  EXPECT_TRUE(error_of([&] { read_checkpoint(path, nullptr); }).empty()) << "the hand-framed good file reads";

  header.mutable_td3()->mutable_actor()->set_parameters(5, std::nanf(""));
  EXPECT_NE(error_of([&] { write_checkpoint(path + ".w", header, nullptr); }).find("td3.actor.parameters[5] = nan"),
            std::string::npos)
      << "write_checkpoint must refuse NaN state";
  EXPECT_FALSE(fs::exists(path + ".w"));
  write_bytes(path, hand_framed_checkpoint(header));
  const std::string error = error_of([&] { read_checkpoint(path, nullptr); });
  EXPECT_NE(error.find("td3.actor.parameters[5] = nan"), std::string::npos) << error;
  EXPECT_NE(error.find(path), std::string::npos) << error;

  auto optimizer = header_of(td3);
  optimizer.mutable_td3()->mutable_critic_optimizers(1)->set_second_moment(3, INFINITY);
  write_bytes(path, hand_framed_checkpoint(optimizer));
  EXPECT_NE(error_of([&] { read_checkpoint(path, nullptr); }).find("td3.critic_optimizers[1].second_moment[3] = inf"),
            std::string::npos);
  // The restore functions refuse it too, whoever calls them.
  EXPECT_NE(error_of([&] { restore_td3(header.td3(), td3); }).find("actor network is not finite"), std::string::npos);
}

TEST(Checkpoint, DamagedFinalCheckpointFallsBackToTheNewestGoodPeriodicOne) {
  Td3 td3(small_config(), layout::kActorObservationSize, layout::kCriticObservationSize, 11, 1);
  const std::string run = temp_dir() + "/fallback-run";
  fs::remove_all(run);
  fs::create_directories(run);
  for (std::uint64_t step : {1000, 2000, 3000}) {
    td3.set_update_counts(step, 0);
    write_periodic_checkpoint(run + "/checkpoints", step, 3, header_of(td3), nullptr, CheckpointWriteOptions{false});
  }
  td3.set_update_counts(3500, 0);
  write_checkpoint(run + "/checkpoint.pb", header_of(td3), nullptr, CheckpointWriteOptions{false});
  EXPECT_EQ(choose_resume_checkpoint(run), run + "/checkpoint.pb");

  std::string bytes = read_bytes(run + "/checkpoint.pb");
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x01);
  write_bytes(run + "/checkpoint.pb", bytes);
  // The newest periodic one holds a NaN (valid CRCs): the one before it is chosen.
  auto poisoned = header_of(td3);
  poisoned.mutable_td3()->mutable_critics(0)->set_parameters(0, std::nanf(""));
  write_bytes(run + "/checkpoints/checkpoint-000000003000.pb", hand_framed_checkpoint(poisoned));
  const auto chosen = choose_resume_checkpoint(run);
  EXPECT_NE(chosen.find("checkpoint-000000002000.pb"), std::string::npos) << chosen;
  EXPECT_EQ(read_checkpoint(chosen, nullptr).td3().critic_updates(), 2000u);

  for (const auto& p : list_periodic_checkpoints(run + "/checkpoints")) write_bytes(p, "damaged");
  const std::string error = error_of([&] { choose_resume_checkpoint(run); });
  EXPECT_NE(error.find("no good checkpoint"), std::string::npos) << error;
  EXPECT_NE(error.find("checkpoint-000000001000.pb"), std::string::npos) << "every refusal is listed: " << error;
}

}  // namespace
}  // namespace l2f::learner
