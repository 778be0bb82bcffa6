// Learner checkpoints (learner/proto/checkpoint.proto): TD3 state, the trainer's state and the
// replay buffer, written atomically (temporary file, fsync, rename). write_checkpoint streams
// record by record and never holds a second copy of the replay buffer in memory (l2f-train's
// checkpoints); the learner service's periodic checkpoints instead copy the state (a replay
// snapshot) and are serialized and written by a thread of their own (BackgroundCheckpointWriter),
// so that updates go on.
// A truncated or corrupt file is rejected with CheckpointError saying where and why.
#pragma once

#include <cstdint>
#include <functional>
#include <future>
#include <stdexcept>
#include <optional>
#include <string>
#include <vector>

#include "checkpoint.pb.h"
#include "l2f/learner/replay_buffer.hpp"
#include "l2f/learner/td3.hpp"
#include "l2f/nn/mlp.hpp"
#include "l2f/nn/optimizer.hpp"
#include "l2f/rng.hpp"

namespace l2f::learner {

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The most update threads a stored run resumes with (the processes' --workers range): a file
// that asks for more is refused before any thread starts. A stored 0 (a field left unset) is 1.
inline constexpr std::uint32_t kMaxStoredWorkers = 64;
// The update threads of a resume: `given` (the process's --workers) when set, else `stored`, the
// count in the checkpoint at `path`. Throws CheckpointError for a stored count above the limit.
int resume_workers(std::optional<int> given, std::uint32_t stored, const std::string& path);

// 3: the single-process trainer keeps its actor's environment state (format 2 kept the episode's
// start and actions and replayed them on resume).
inline constexpr std::uint32_t kCheckpointFormatVersion = 3;

// Conversions between the in-memory state and its messages; restore_* throw CheckpointError
// when the stored shapes differ from the object's.
void save_rng(const Rng& rng, checkpoint::RngState* out);
void save_rng(const Rng::State& state, checkpoint::RngState* out);
Rng::State restore_rng(const checkpoint::RngState& state);
void save_network(const nn::Mlp<float>& network, checkpoint::Network* out);
void restore_network(const checkpoint::Network& stored, nn::Mlp<float>& network, const std::string& what);
void save_adam(const nn::Adam<float>& adam, checkpoint::AdamState* out);
void restore_adam(const checkpoint::AdamState& stored, nn::Adam<float>& adam, const std::string& what);
void save_td3(const Td3& td3, checkpoint::Td3State* out);
// The Td3 must have been built with the same config and worker count.
void restore_td3(const checkpoint::Td3State& stored, Td3& td3);

struct CheckpointWriteOptions {
  // fsync the file before the rename and the directory after it (survives power loss, not only
  // a killed process).
  bool durable = true;
};

// Writes `header` and, when `replay` is not null, the replay buffer (header.has_replay is set
// accordingly) to `path` atomically. Throws CheckpointError on I/O failure (the previous file
// at `path` is then untouched).
void write_checkpoint(const std::string& path, checkpoint::CheckpointHeader header, const ReplayBuffer* replay,
                      const CheckpointWriteOptions& options = {});

// A checkpoint's state taken at one moment, to be written later: the header and a snapshot of
// the replay buffer (none when the checkpoint leaves the buffer out). Taking it copies memory
// (about 0.1 s for a full 1M-step buffer, bench/bench_learner.cpp's checkpoint_state_s), a
// fraction of serializing it, which the writer does.
struct CheckpointState {
  checkpoint::CheckpointHeader header;
  std::optional<ReplaySnapshot> replay;
};
// Throws CheckpointError for non-finite state, as write_checkpoint does, before copying anything.
CheckpointState take_checkpoint_state(checkpoint::CheckpointHeader header, const ReplayBuffer* replay);
// Writes the state as write_checkpoint(path, header, replay) would have when it was taken.
void write_checkpoint(const std::string& path, const CheckpointState& state,
                      const CheckpointWriteOptions& options = {});

// Reads and checks the header; when the file holds a replay buffer and `replay` is not null,
// streams it into *replay (which must have the stored capacity and history length). Every
// record's CRC is checked and the END record must be present; a non-finite network parameter or
// optimizer moment is refused, naming the field (e.g. "td3.critics[1].parameters[17] = nan").
// Throws CheckpointError. write_checkpoint refuses non-finite state the same way.
checkpoint::CheckpointHeader read_checkpoint(const std::string& path, ReplayBuffer* replay);
// The same, with the buffer chosen once the header is known (e.g. built from its config):
// `replay_for` is called with the checked header and returns the buffer to fill, or null.
checkpoint::CheckpointHeader read_checkpoint(
    const std::string& path, const std::function<ReplayBuffer*(const checkpoint::CheckpointHeader&)>& replay_for);

// The checkpoint a resume of `run_directory` continues from: run_directory/checkpoint.pb, or when
// it is missing or damaged (truncated, a CRC mismatch, not finite, ...) the newest good periodic
// checkpoint; every one refused is logged with why, and the fallback is said. Each candidate is
// read in full (every record's CRC). Throws CheckpointError listing why each was refused.
std::string choose_resume_checkpoint(const std::string& run_directory);

// Writes `directory`/checkpoint-<step, 12 digits>.pb and removes all but the newest `keep` of
// that name pattern; returns the path written.
std::string write_periodic_checkpoint(const std::string& directory, std::uint64_t step, std::uint32_t keep,
                                      const checkpoint::CheckpointHeader& header, const ReplayBuffer* replay,
                                      const CheckpointWriteOptions& options = {});
std::string write_periodic_checkpoint(const std::string& directory, std::uint64_t step, std::uint32_t keep,
                                      const CheckpointState& state, const CheckpointWriteOptions& options = {});

// Writes periodic checkpoints on a thread of its own, one at a time: the caller takes the state
// (take_checkpoint_state, consistent at one moment) and goes on while it is serialized, written,
// fsynced, renamed and the old ones pruned. Holds the state until the write is done.
class BackgroundCheckpointWriter {
 public:
  BackgroundCheckpointWriter() = default;
  // Waits for the write in flight and logs its outcome.
  ~BackgroundCheckpointWriter();
  BackgroundCheckpointWriter(const BackgroundCheckpointWriter&) = delete;
  BackgroundCheckpointWriter& operator=(const BackgroundCheckpointWriter&) = delete;

  // Waits for the previous write (rethrowing its failure, see wait), then starts writing
  // `state` as write_periodic_checkpoint(directory, step, keep, ...) does.
  void write_periodic(std::string directory, std::uint64_t step, std::uint32_t keep, CheckpointState state,
                      CheckpointWriteOptions options = {});
  // Waits for the write in flight: the path it wrote, nullopt when none was in flight; its
  // CheckpointError (or filesystem error) is thrown here, once. The older files stay.
  std::optional<std::string> wait();

 private:
  std::future<std::string> pending_;
};

// The periodic checkpoints in `directory`, oldest first.
std::vector<std::string> list_periodic_checkpoints(const std::string& directory);

// Policy versions never go backwards, also when a learner dies between checkpoints (it may have
// published versions its last checkpoint does not know): before publishing beyond the reserved
// version the learner durably reserves a block of versions in `run_directory`/
// policy_version.reserved, and a resumed learner continues above what was reserved.
std::string policy_version_reservation_path(const std::string& run_directory);
// The file holds "<run id> <version>". Atomic (write, fsync, rename); throws CheckpointError.
void write_policy_version_reservation(const std::string& run_directory, const std::string& run_id,
                                      std::uint64_t reserved_up_to);
// The version reserved for `run_id`; nullopt when there is no file or it belongs to another run.
// Throws CheckpointError naming the file when it is damaged.
std::optional<std::uint64_t> read_policy_version_reservation(const std::string& run_directory,
                                                             const std::string& run_id);

}  // namespace l2f::learner
