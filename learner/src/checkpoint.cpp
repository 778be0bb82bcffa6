// Checkpoint files (learner/include/l2f/learner/checkpoint.hpp, learner/proto/checkpoint.proto).
#include "l2f/learner/checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <regex>

#include "l2f/file_io.hpp"
#include "l2f/policy.hpp"

namespace l2f::learner {
namespace {

constexpr char kMagic[8] = {'L', '2', 'F', 'C', 'K', 'P', 'T', '1'};
enum RecordType : std::uint32_t { kHeader = 1, kReplay = 2, kEnd = 3 };
// Far above any real record (replay records are about 4 MiB, the header well below 1 MiB):
// a corrupt length field fails here rather than in an allocation.
constexpr std::uint32_t kMaxRecordBytes = 256u << 20;

std::string errno_text() { return std::strerror(errno); }

void put_u32(unsigned char* out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out[i] = static_cast<unsigned char>((v >> (8 * i)) & 0xFF);
}
std::uint32_t get_u32(const unsigned char* in) {
  return std::uint32_t(in[0]) | std::uint32_t(in[1]) << 8 | std::uint32_t(in[2]) << 16 | std::uint32_t(in[3]) << 24;
}

// A file descriptor that is closed on every path.
class File {
 public:
  File(const std::string& path, int flags, mode_t mode = 0644) : path_(path), fd_(::open(path.c_str(), flags, mode)) {}
  ~File() {
    if (fd_ >= 0) ::close(fd_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  bool ok() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  void write_all(const void* data, std::size_t bytes) {
    const auto* p = static_cast<const char*>(data);
    while (bytes > 0) {
      const ssize_t n = ::write(fd_, p, bytes);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw CheckpointError("cannot write checkpoint " + path_ + ": " + errno_text());
      p += n;
      bytes -= static_cast<std::size_t>(n);
    }
  }
  // Reads up to `bytes`; fewer only at the end of the file.
  std::size_t read_some(void* data, std::size_t bytes) {
    auto* p = static_cast<char*>(data);
    std::size_t done = 0;
    while (done < bytes) {
      const ssize_t n = ::read(fd_, p + done, bytes - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) throw CheckpointError("cannot read checkpoint " + path_ + ": " + errno_text());
      if (n == 0) break;
      done += static_cast<std::size_t>(n);
    }
    return done;
  }
  void close_checked() {
    if (fd_ >= 0 && ::close(fd_) != 0) {
      fd_ = -1;
      throw CheckpointError("cannot close checkpoint " + path_ + ": " + errno_text());
    }
    fd_ = -1;
  }

 private:
  std::string path_;
  int fd_;
};

// A record's frame (type, length, CRC of the payload), then its payload.
void write_record(File& file, RecordType type, const void* payload, std::size_t bytes) {
  if (bytes > kMaxRecordBytes) throw CheckpointError("checkpoint record of " + std::to_string(bytes) + " bytes");
  unsigned char head[12];
  put_u32(head, type);
  put_u32(head + 4, static_cast<std::uint32_t>(bytes));
  put_u32(head + 8, policy::crc32(payload, bytes));
  file.write_all(head, sizeof head);
  file.write_all(payload, bytes);
}

// Reads records in order, checking each one's frame and CRC.
class RecordReader {
 public:
  RecordReader(File& file, const std::string& path) : file_(file), path_(path) {}

  // The next record's type; its payload is then in payload(). Throws on a cut or corrupt frame.
  RecordType next() {
    unsigned char head[12];
    const std::size_t got = file_.read_some(head, sizeof head);
    if (got != sizeof head) fail("truncated: the file ends inside a record header");
    const std::uint32_t type = get_u32(head), bytes = get_u32(head + 4), crc = get_u32(head + 8);
    if (type < kHeader || type > kEnd) fail("corrupt: unknown record type " + std::to_string(type));
    if (bytes > kMaxRecordBytes) fail("corrupt: record length " + std::to_string(bytes));
    payload_.resize(bytes);
    if (file_.read_some(payload_.data(), bytes) != bytes) fail("truncated: the file ends inside a record");
    if (policy::crc32(payload_.data(), bytes) != crc) fail("corrupt: record CRC-32 mismatch");
    ++records_;
    return static_cast<RecordType>(type);
  }
  const std::string& payload() const { return payload_; }
  [[noreturn]] void fail(const std::string& why) const {
    throw CheckpointError("checkpoint " + path_ + " (record " + std::to_string(records_) + ") is " + why);
  }

 private:
  File& file_;
  std::string path_;
  std::string payload_;
  std::uint64_t records_ = 0;
};

template <typename Repeated>
Eigen::VectorXf to_vector(const Repeated& values) {
  Eigen::VectorXf v(values.size());
  for (int i = 0; i < values.size(); ++i) v[i] = values.Get(i);
  return v;
}

template <typename Repeated>
void assign(Repeated* out, const Eigen::VectorXf& v) {
  // One block copy (the service keeps its last good state this way at every policy it
  // publishes: about 106,000 values each time).
  out->Clear();
  out->Add(v.data(), v.data() + v.size());
}

// The first non-finite value of `values` as "what[i] = value", or empty.
template <typename Repeated>
std::string first_non_finite(const Repeated& values, const std::string& what) {
  for (int i = 0; i < values.size(); ++i)
    if (!std::isfinite(values.Get(i))) return what + "[" + std::to_string(i) + "] = " + std::to_string(values.Get(i));
  return {};
}

std::string non_finite_in(const checkpoint::Network& n, const std::string& what) {
  return first_non_finite(n.parameters(), what + ".parameters");
}

std::string non_finite_in(const checkpoint::AdamState& a, const std::string& what) {
  auto bad = first_non_finite(a.first_moment(), what + ".first_moment");
  return bad.empty() ? first_non_finite(a.second_moment(), what + ".second_moment") : bad;
}

void sync_directory(const std::string& path) {
  const std::string dir = std::filesystem::path(path).parent_path().string();
  File d(dir.empty() ? "." : dir, O_RDONLY | O_DIRECTORY);
  if (d.ok()) ::fsync(d.fd());
}

}  // namespace

void save_rng(const Rng::State& state, checkpoint::RngState* out) {
  out->Clear();
  for (std::uint64_t w : state.s) out->add_words(w);
  out->set_cached_normal(state.cached_normal);
  out->set_normal_cached(state.has_cached_normal);
}

void save_rng(const Rng& rng, checkpoint::RngState* out) { save_rng(rng.state(), out); }

Rng::State restore_rng(const checkpoint::RngState& stored) {
  if (stored.words_size() != 4)
    throw CheckpointError("checkpoint RNG state has " + std::to_string(stored.words_size()) + " words, expected 4");
  Rng::State s;
  for (int i = 0; i < 4; ++i) s.s[static_cast<std::size_t>(i)] = stored.words(i);
  s.cached_normal = stored.cached_normal();
  s.has_cached_normal = stored.normal_cached();
  return s;
}

void save_network(const nn::Mlp<float>& network, checkpoint::Network* out) {
  out->Clear();
  out->set_input_size(static_cast<std::uint32_t>(network.input_size()));
  for (const auto& layer : network.layers()) {
    out->add_output_sizes(static_cast<std::uint32_t>(layer.output_size));
    out->add_activations(static_cast<std::uint32_t>(layer.activation));
  }
  assign(out->mutable_parameters(), network.parameters());
}

void restore_network(const checkpoint::Network& stored, nn::Mlp<float>& network, const std::string& what) {
  bool same = stored.input_size() == static_cast<std::uint32_t>(network.input_size()) &&
              stored.output_sizes_size() == network.layer_count() &&
              stored.activations_size() == network.layer_count() &&
              stored.parameters_size() == network.parameter_count();
  for (int l = 0; same && l < network.layer_count(); ++l)
    same = stored.output_sizes(l) == static_cast<std::uint32_t>(network.layer(l).output_size) &&
           stored.activations(l) == static_cast<std::uint32_t>(network.layer(l).activation);
  if (!same)
    throw CheckpointError("checkpoint " + what + " network has another architecture than the config's (" +
                          std::to_string(stored.parameters_size()) + " parameters stored, " +
                          std::to_string(network.parameter_count()) + " expected)");
  if (const auto bad = non_finite_in(stored, what); !bad.empty())
    throw CheckpointError("checkpoint " + what + " network is not finite: " + bad);
  network.parameters() = to_vector(stored.parameters());
}

void save_adam(const nn::Adam<float>& adam, checkpoint::AdamState* out) {
  out->Clear();
  assign(out->mutable_first_moment(), adam.first_moment());
  assign(out->mutable_second_moment(), adam.second_moment());
  out->set_step_count(adam.step_count());
}

void restore_adam(const checkpoint::AdamState& stored, nn::Adam<float>& adam, const std::string& what) {
  if (stored.first_moment_size() != adam.first_moment().size() ||
      stored.second_moment_size() != adam.second_moment().size())
    throw CheckpointError("checkpoint " + what + " optimizer has " + std::to_string(stored.first_moment_size()) +
                          " moments, expected " + std::to_string(adam.first_moment().size()));
  if (const auto bad = non_finite_in(stored, what); !bad.empty())
    throw CheckpointError("checkpoint " + what + " optimizer state is not finite: " + bad);
  adam.restore(to_vector(stored.first_moment()), to_vector(stored.second_moment()), stored.step_count());
}

void save_td3(const Td3& td3, checkpoint::Td3State* out) {
  out->Clear();
  save_network(td3.actor(), out->mutable_actor());
  save_network(td3.actor_target(), out->mutable_actor_target());
  for (int i = 0; i < 2; ++i) {
    save_network(td3.critic(i), out->add_critics());
    save_network(td3.critic_target(i), out->add_critic_targets());
    save_adam(td3.critic_optimizer(i), out->add_critic_optimizers());
  }
  save_adam(td3.actor_optimizer(), out->mutable_actor_optimizer());
  for (int s = 0; s < td3.shares(); ++s) save_rng(td3.share_rng(s), out->add_worker_rngs());
  out->set_critic_updates(td3.critic_updates());
  out->set_actor_updates(td3.actor_updates());
}

int resume_workers(std::optional<int> given, std::uint32_t stored, const std::string& path) {
  if (given) return *given;
  if (stored > kMaxStoredWorkers)
    throw CheckpointError("checkpoint " + path + " holds " + std::to_string(stored) + " update workers, more than " +
                          std::to_string(kMaxStoredWorkers));
  return static_cast<int>(std::max<std::uint32_t>(stored, 1));
}

void restore_td3(const checkpoint::Td3State& stored, Td3& td3) {
  if (stored.critics_size() != 2 || stored.critic_targets_size() != 2 || stored.critic_optimizers_size() != 2)
    throw CheckpointError("checkpoint TD3 state does not hold two critics, targets and optimizers");
  if (stored.worker_rngs_size() != td3.shares())
    throw CheckpointError("checkpoint was written with " + std::to_string(stored.worker_rngs_size()) +
                          " minibatch shares, this learner has " + std::to_string(td3.shares()) +
                          " (td3.update_shares and the worker count; the update is exact only with the same count)");
  restore_network(stored.actor(), td3.actor(), "actor");
  restore_network(stored.actor_target(), td3.actor_target(), "actor target");
  for (int i = 0; i < 2; ++i) {
    restore_network(stored.critics(i), td3.critic(i), "critic " + std::to_string(i + 1));
    restore_network(stored.critic_targets(i), td3.critic_target(i), "critic target " + std::to_string(i + 1));
    restore_adam(stored.critic_optimizers(i), td3.critic_optimizer(i), "critic " + std::to_string(i + 1));
  }
  restore_adam(stored.actor_optimizer(), td3.actor_optimizer(), "actor");
  for (int s = 0; s < td3.shares(); ++s) td3.share_rng(s).set_state(restore_rng(stored.worker_rngs(s)));
  td3.set_update_counts(stored.critic_updates(), stored.actor_updates());
}

std::string non_finite_in(const checkpoint::Td3State& td3) {
  std::string bad = non_finite_in(td3.actor(), "td3.actor");
  if (bad.empty()) bad = non_finite_in(td3.actor_target(), "td3.actor_target");
  for (int i = 0; bad.empty() && i < td3.critics_size(); ++i)
    bad = non_finite_in(td3.critics(i), "td3.critics[" + std::to_string(i) + "]");
  for (int i = 0; bad.empty() && i < td3.critic_targets_size(); ++i)
    bad = non_finite_in(td3.critic_targets(i), "td3.critic_targets[" + std::to_string(i) + "]");
  if (bad.empty()) bad = non_finite_in(td3.actor_optimizer(), "td3.actor_optimizer");
  for (int i = 0; bad.empty() && i < td3.critic_optimizers_size(); ++i)
    bad = non_finite_in(td3.critic_optimizers(i), "td3.critic_optimizers[" + std::to_string(i) + "]");
  return bad;
}

namespace {

// The whole file (magic, header, replay records, end record) into `file`; `Replay` is a
// ReplayBuffer or a ReplaySnapshot. Refuses a non-finite network or optimizer state before
// anything is written.
template <typename Replay>
void emit_checkpoint(File& file, const std::string& what, checkpoint::CheckpointHeader header, const Replay* replay) {
  if (const auto bad = learner::non_finite_in(header.td3()); !bad.empty())
    throw CheckpointError("refusing to write checkpoint " + what + ": " + bad);
  header.set_format_version(kCheckpointFormatVersion);
  header.set_has_replay(replay != nullptr);
  std::string bytes;
  if (!header.SerializeToString(&bytes)) throw CheckpointError("cannot serialize the checkpoint header for " + what);
  file.write_all(kMagic, sizeof kMagic);
  write_record(file, kHeader, bytes.data(), bytes.size());
  bytes.clear();
  bytes.shrink_to_fit();
  checkpoint::CheckpointTrailer trailer;
  std::uint64_t replay_bytes = 0, replay_records = 0;
  if (replay != nullptr) {
    // Each chunk the buffer hands out becomes one record: nothing more is buffered here.
    replay->save([&](std::string& record) {
      replay_bytes += record.size();
      ++replay_records;
      write_record(file, kReplay, record.data(), record.size());
    });
  }
  trailer.set_replay_bytes(replay_bytes);
  trailer.set_replay_records(replay_records);
  const std::string end = trailer.SerializeAsString();
  write_record(file, kEnd, end.data(), end.size());
}

// Writes `path` atomically: `fill(file)` writes the content to path.tmp, which is fsynced,
// closed and renamed over `path` (and the directory fsynced) when the options ask for it.
template <typename Fill>
void write_atomically(const std::string& path, const CheckpointWriteOptions& options, Fill&& fill) {
  const std::string temporary = path + ".tmp";
  try {
    File file(temporary, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC);
    if (!file.ok()) throw CheckpointError("cannot create checkpoint " + temporary + ": " + errno_text());
    fill(file);
    if (options.durable && ::fsync(file.fd()) != 0)
      throw CheckpointError("cannot fsync checkpoint " + temporary + ": " + errno_text());
    file.close_checked();
  } catch (...) {
    std::remove(temporary.c_str());
    throw;
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    const std::string why = errno_text();
    std::remove(temporary.c_str());
    throw CheckpointError("cannot rename " + temporary + " to " + path + ": " + why);
  }
  if (options.durable) sync_directory(path);
}

std::string periodic_checkpoint_path(const std::string& directory, std::uint64_t step) {
  char name[40];
  std::snprintf(name, sizeof name, "checkpoint-%012llu.pb", static_cast<unsigned long long>(step));
  return (std::filesystem::path(directory) / name).string();
}

void prune_periodic_checkpoints(const std::string& directory, std::uint32_t keep) {
  auto all = list_periodic_checkpoints(directory);
  const std::size_t kept = std::max<std::uint32_t>(keep, 1);
  for (std::size_t i = 0; i + kept < all.size(); ++i) std::filesystem::remove(all[i]);
}

}  // namespace

void write_checkpoint(const std::string& path, checkpoint::CheckpointHeader header, const ReplayBuffer* replay,
                      const CheckpointWriteOptions& options) {
  // Checked before the temporary file exists: a refused state leaves nothing behind.
  if (const auto bad = non_finite_in(header.td3()); !bad.empty())
    throw CheckpointError("refusing to write checkpoint " + path + ": " + bad);
  write_atomically(path, options, [&](File& file) { emit_checkpoint(file, path, std::move(header), replay); });
}

CheckpointState take_checkpoint_state(checkpoint::CheckpointHeader header, const ReplayBuffer* replay) {
  if (const auto bad = non_finite_in(header.td3()); !bad.empty())
    throw CheckpointError("refusing to take a checkpoint: " + bad);
  CheckpointState state;
  state.header = std::move(header);
  if (replay != nullptr) state.replay = replay->snapshot();
  return state;
}

void write_checkpoint(const std::string& path, const CheckpointState& state, const CheckpointWriteOptions& options) {
  if (const auto bad = non_finite_in(state.header.td3()); !bad.empty())
    throw CheckpointError("refusing to write checkpoint " + path + ": " + bad);
  write_atomically(path, options, [&](File& file) {
    emit_checkpoint(file, path, state.header, state.replay ? &*state.replay : nullptr);
  });
}

checkpoint::CheckpointHeader read_checkpoint(const std::string& path, ReplayBuffer* replay) {
  return read_checkpoint(path, [replay](const checkpoint::CheckpointHeader&) { return replay; });
}

checkpoint::CheckpointHeader read_checkpoint(
    const std::string& path, const std::function<ReplayBuffer*(const checkpoint::CheckpointHeader&)>& replay_for) {
  File file(path, O_RDONLY | O_CLOEXEC);
  if (!file.ok()) throw CheckpointError("cannot open checkpoint " + path + ": " + errno_text());
  char magic[sizeof kMagic];
  if (file.read_some(magic, sizeof magic) != sizeof magic || std::memcmp(magic, kMagic, sizeof kMagic) != 0)
    throw CheckpointError("checkpoint " + path + " is not an l2f checkpoint (bad magic; truncated or another file)");
  RecordReader reader(file, path);
  if (reader.next() != kHeader) reader.fail("corrupt: the first record is not the header");
  checkpoint::CheckpointHeader header;
  if (!header.ParseFromString(reader.payload())) reader.fail("corrupt: the header does not parse");
  if (header.format_version() != kCheckpointFormatVersion)
    reader.fail("of format version " + std::to_string(header.format_version()) + ", this code reads " +
                std::to_string(kCheckpointFormatVersion));
  if (const auto bad = non_finite_in(header.td3()); !bad.empty()) reader.fail("not finite: header " + bad);

  ReplayBuffer* replay = replay_for(header);
  std::uint64_t replay_bytes = 0, replay_records = 0;
  RecordType type = reader.next();
  if (header.has_replay() && replay != nullptr) {
    // The buffer pulls its records one at a time; each is fetched (and its CRC checked) then.
    bool first = true;
    try {
      replay->load([&]() -> std::optional<std::string_view> {
        if (!first) type = reader.next();
        first = false;
        if (type == kHeader) reader.fail("corrupt: a second header record");
        if (type != kReplay) return std::nullopt;
        replay_bytes += reader.payload().size();
        ++replay_records;
        return std::string_view(reader.payload());
      });
    } catch (const CheckpointError&) {
      throw;
    } catch (const std::exception& e) {
      throw CheckpointError("checkpoint " + path + ": replay buffer rejected: " + e.what());
    }
    // load() asked past its end record and saw the record that follows the replay data.
  } else {
    while (type == kReplay) {
      replay_bytes += reader.payload().size();
      ++replay_records;
      type = reader.next();
    }
  }
  if (type != kEnd) reader.fail("corrupt: unexpected record after the replay buffer");
  checkpoint::CheckpointTrailer trailer;
  if (!trailer.ParseFromString(reader.payload())) reader.fail("corrupt: the end record does not parse");
  if (trailer.replay_bytes() != replay_bytes || trailer.replay_records() != replay_records)
    reader.fail("inconsistent: the end record counts " + std::to_string(trailer.replay_records()) +
                " replay records, the file has " + std::to_string(replay_records));
  char extra;
  if (file.read_some(&extra, 1) != 0) reader.fail("corrupt: bytes after the end record");
  return header;
}

std::string choose_resume_checkpoint(const std::string& run_directory) {
  std::vector<std::string> candidates;
  const std::string final_path = run_directory + "/checkpoint.pb";
  if (std::filesystem::exists(final_path)) candidates.push_back(final_path);
  const auto periodic = list_periodic_checkpoints(run_directory + "/checkpoints");
  candidates.insert(candidates.end(), periodic.rbegin(), periodic.rend());
  if (candidates.empty()) throw CheckpointError("no checkpoint in " + run_directory);
  std::string refused;
  for (const auto& path : candidates) {
    try {
      read_checkpoint(path, nullptr);
      if (!refused.empty()) spdlog::warn("resuming from {} instead (the newest good checkpoint)", path);
      return path;
    } catch (const CheckpointError& e) {
      spdlog::warn("cannot resume from {}: {}", path, e.what());
      refused += "\n  " + std::string(e.what());
    }
  }
  throw CheckpointError("no good checkpoint in " + run_directory + ":" + refused);
}

std::vector<std::string> list_periodic_checkpoints(const std::string& directory) {
  std::vector<std::string> found;
  std::error_code ec;
  if (!std::filesystem::is_directory(directory, ec)) return found;
  static const std::regex name(R"(checkpoint-[0-9]{12}\.pb)");
  for (const auto& entry : std::filesystem::directory_iterator(directory, ec))
    if (entry.is_regular_file() && std::regex_match(entry.path().filename().string(), name))
      found.push_back(entry.path().string());
  // Zero-padded steps: name order is step order.
  std::sort(found.begin(), found.end());
  return found;
}

std::string write_periodic_checkpoint(const std::string& directory, std::uint64_t step, std::uint32_t keep,
                                      const checkpoint::CheckpointHeader& header, const ReplayBuffer* replay,
                                      const CheckpointWriteOptions& options) {
  std::filesystem::create_directories(directory);
  const std::string path = periodic_checkpoint_path(directory, step);
  write_checkpoint(path, header, replay, options);
  prune_periodic_checkpoints(directory, keep);
  return path;
}

std::string write_periodic_checkpoint(const std::string& directory, std::uint64_t step, std::uint32_t keep,
                                      const CheckpointState& state, const CheckpointWriteOptions& options) {
  std::filesystem::create_directories(directory);
  const std::string path = periodic_checkpoint_path(directory, step);
  write_checkpoint(path, state, options);
  prune_periodic_checkpoints(directory, keep);
  return path;
}

BackgroundCheckpointWriter::~BackgroundCheckpointWriter() {
  if (!pending_.valid()) return;
  try {
    spdlog::info("checkpoint {}", pending_.get());
  } catch (const std::exception& e) {
    spdlog::error("the periodic checkpoint written in the background failed: {}", e.what());
  }
}

void BackgroundCheckpointWriter::write_periodic(std::string directory, std::uint64_t step, std::uint32_t keep,
                                                CheckpointState state, CheckpointWriteOptions options) {
  wait();
  pending_ = std::async(std::launch::async, [directory = std::move(directory), step, keep, state = std::move(state),
                                             options] {
    return write_periodic_checkpoint(directory, step, keep, state, options);
  });
}

std::optional<std::string> BackgroundCheckpointWriter::wait() {
  if (!pending_.valid()) return std::nullopt;
  return pending_.get();
}

std::string policy_version_reservation_path(const std::string& run_directory) {
  return run_directory + "/policy_version.reserved";
}

void write_policy_version_reservation(const std::string& run_directory, const std::string& run_id,
                                      std::uint64_t reserved_up_to) {
  const std::string path = policy_version_reservation_path(run_directory);
  try {
    write_file_atomically(path, run_id + " " + std::to_string(reserved_up_to) + "\n");
  } catch (const AtomicWriteError& e) {
    throw CheckpointError(e.what());
  }
}

std::optional<std::uint64_t> read_policy_version_reservation(const std::string& run_directory,
                                                             const std::string& run_id) {
  const std::string path = policy_version_reservation_path(run_directory);
  File file(path, O_RDONLY | O_CLOEXEC);
  if (!file.ok()) {
    if (errno == ENOENT) return std::nullopt;
    throw CheckpointError("cannot open " + path + ": " + errno_text());
  }
  char buffer[512] = {};
  const std::string text(buffer, file.read_some(buffer, sizeof buffer));
  const auto damaged = [&] {
    return CheckpointError(path + " is not a policy version reservation (\"<run id> <version>\"); if it is "
                           "damaged, delete it and resume only when no consumer has seen versions above the "
                           "checkpoint's");
  };
  const auto space = text.find(' ');
  if (space == std::string::npos || space == 0 || text.empty() || text.back() != '\n') throw damaged();
  const std::string digits = text.substr(space + 1, text.size() - space - 2);
  if (digits.empty() || digits.size() > 19 || digits.find_first_not_of("0123456789") != std::string::npos)
    throw damaged();
  if (text.compare(0, space, run_id) != 0) return std::nullopt;
  return std::stoull(digits);
}

}  // namespace l2f::learner
