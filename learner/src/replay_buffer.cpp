// Compact replay buffer (see replay_buffer.hpp for what is stored and what is sampleable).
#include "l2f/learner/replay_buffer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include <sys/mman.h>

#include "l2f/config.hpp"

namespace l2f::learner {
namespace {

constexpr int kActorState = layout::kActorStateSize;
constexpr int kCritic = layout::kCriticObservationSize;
constexpr int kAction = layout::kActionSize;

template <std::size_t N>
bool all_finite(const std::array<float, N>& values) {
  for (float v : values)
    if (!std::isfinite(v)) return false;
  return true;
}

bool in_unit_range(float v) { return v >= -1.0f && v <= 1.0f; }

// Checksum of one checkpoint frame: 64-bit words through a multiply-xorshift chain. It detects
// corruption and truncation, it is not a defence against forgery. The frame index is the seed,
// so frames that are swapped, repeated or dropped fail too.
std::uint64_t checksum_of(const std::uint8_t* data, std::size_t bytes, std::uint64_t frame_index) {
  constexpr std::uint64_t kMultiplier = 0x9E3779B97F4A7C15ULL;
  std::uint64_t h = (frame_index + 1) * 0xD6E8FEB86659FD93ULL ^ bytes;
  std::size_t i = 0;
  for (; i + 8 <= bytes; i += 8) {
    std::uint64_t word;
    std::memcpy(&word, data + i, 8);
    h = (h ^ word) * kMultiplier;
    h ^= h >> 29;
  }
  for (; i < bytes; ++i) {
    h = (h ^ data[i]) * kMultiplier;
    h ^= h >> 29;
  }
  h ^= h >> 32;
  h *= 0xD6E8FEB86659FD93ULL;
  return h ^ (h >> 32);
}

constexpr char kMagic[8] = {'L', '2', 'F', 'R', 'E', 'P', 'L', 'Y'};
constexpr char kTrailer[8] = {'L', '2', 'F', 'R', 'E', 'N', 'D', '.'};
constexpr std::uint32_t kFormatVersion = 1;
constexpr std::size_t kFrameHeaderBytes = 4;
constexpr std::size_t kFrameChecksumBytes = 8;

// Logical bytes -> frames [u32 payload bytes][payload][u64 checksum], each at most kChunkBytes
// of payload: memory beyond the buffer itself stays at one frame.
class FrameWriter {
 public:
  explicit FrameWriter(const std::function<void(const void*, std::size_t)>& write_chunk)
      : write_chunk_(write_chunk), frame_(kFrameHeaderBytes) {}

  void put(const void* data, std::size_t bytes) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    while (bytes > 0) {
      const std::size_t used = frame_.size() - kFrameHeaderBytes;
      const std::size_t n = std::min(bytes, ReplayBuffer::kChunkBytes - used);
      frame_.insert(frame_.end(), p, p + n);
      p += n;
      bytes -= n;
      if (used + n == ReplayBuffer::kChunkBytes) flush();
    }
  }
  template <typename T>
  void put_value(const T& value) {
    put(&value, sizeof(T));
  }
  void flush() {
    const std::size_t used = frame_.size() - kFrameHeaderBytes;
    if (used == 0) return;
    const auto length = static_cast<std::uint32_t>(used);
    std::memcpy(frame_.data(), &length, kFrameHeaderBytes);
    const std::uint64_t checksum = checksum_of(frame_.data() + kFrameHeaderBytes, used, frames_);
    const auto* c = reinterpret_cast<const std::uint8_t*>(&checksum);
    frame_.insert(frame_.end(), c, c + kFrameChecksumBytes);
    write_chunk_(frame_.data(), frame_.size());
    ++frames_;
    frame_.resize(kFrameHeaderBytes);
  }

 private:
  const std::function<void(const void*, std::size_t)>& write_chunk_;
  std::vector<std::uint8_t> frame_;  // header, payload so far; grows to one full frame at most
  std::uint64_t frames_ = 0;
};

class FrameReader {
 public:
  explicit FrameReader(const std::function<std::size_t(void*, std::size_t)>& read_exact)
      : read_exact_(read_exact) {}

  void get(void* data, std::size_t bytes, const char* what) {
    auto* p = static_cast<std::uint8_t*>(data);
    while (bytes > 0) {
      if (position_ == length_) next_frame(what);
      const std::size_t n = std::min(bytes, length_ - position_);
      std::memcpy(p, payload_.data() + position_, n);
      position_ += n;
      p += n;
      bytes -= n;
    }
  }
  template <typename T>
  T get_value(const char* what) {
    T value;
    get(&value, sizeof(T), what);
    return value;
  }
  // The replay data must end exactly at a frame end (the caller's stream may go on after it).
  bool at_frame_end() const { return position_ == length_; }

 private:
  void read_fully(void* data, std::size_t bytes, const char* what) {
    const std::size_t got = read_exact_(data, bytes);
    if (got != bytes)
      throw std::runtime_error("replay checkpoint truncated: frame " + std::to_string(frames_) + " (" + what +
                               ") ended after " + std::to_string(got) + " of " + std::to_string(bytes) + " bytes");
  }
  void next_frame(const char* what) {
    std::uint32_t length = 0;
    read_fully(&length, kFrameHeaderBytes, what);
    if (length == 0 || length > ReplayBuffer::kChunkBytes)
      throw std::runtime_error("replay checkpoint corrupt: frame " + std::to_string(frames_) + " (" + what +
                               ") has length " + std::to_string(length) + ", expected 1.." +
                               std::to_string(ReplayBuffer::kChunkBytes));
    payload_.resize(length + kFrameChecksumBytes);
    read_fully(payload_.data(), length + kFrameChecksumBytes, what);
    std::uint64_t stored = 0;
    std::memcpy(&stored, payload_.data() + length, kFrameChecksumBytes);
    if (stored != checksum_of(payload_.data(), length, frames_))
      throw std::runtime_error("replay checkpoint corrupt: checksum mismatch in frame " + std::to_string(frames_) +
                               " (" + what + ")");
    ++frames_;
    length_ = length;
    position_ = 0;
  }

  const std::function<std::size_t(void*, std::size_t)>& read_exact_;
  std::vector<std::uint8_t> payload_;
  std::size_t length_ = 0;
  std::size_t position_ = 0;
  std::uint64_t frames_ = 0;
};

template <typename Vector>
void put_array(FrameWriter& writer, const Vector& values, std::size_t count) {
  writer.put(values.data(), count * sizeof(typename Vector::value_type));
}
template <typename Vector>
void get_array(FrameReader& reader, Vector& values, std::size_t count, const char* what) {
  reader.get(values.data(), count * sizeof(typename Vector::value_type), what);
}

// The rejection counters in their checkpoint order.
template <typename Counts>
auto rejection_fields(Counts& r) {
  return std::array{&r.non_finite,   &r.action_out_of_range,    &r.terminated_and_truncated,
                    &r.episode_start_missing, &r.step_gap,      &r.step_repeat,
                    &r.step_after_episode_end, &r.stale_episode, &r.history_action_mismatch};
}

[[noreturn]] void corrupt(const std::string& message) {
  throw std::runtime_error("replay checkpoint corrupt: " + message);
}

}  // namespace

std::uint64_t ReplayBuffer::frame_checksum(const void* payload, std::size_t bytes, std::uint64_t frame_index) {
  return checksum_of(static_cast<const std::uint8_t*>(payload), bytes, frame_index);
}

std::uint64_t RejectionCounts::total() const {
  return non_finite + action_out_of_range + terminated_and_truncated + episode_start_missing + step_gap +
         step_repeat + step_after_episode_end + stale_episode + history_action_mismatch;
}

std::map<std::string, std::uint64_t> RejectionCounts::as_map() const {
  return {{"non_finite", non_finite},
          {"action_out_of_range", action_out_of_range},
          {"terminated_and_truncated", terminated_and_truncated},
          {"episode_start_missing", episode_start_missing},
          {"step_gap", step_gap},
          {"step_repeat", step_repeat},
          {"step_after_episode_end", step_after_episode_end},
          {"stale_episode", stale_episode},
          {"history_action_mismatch", history_action_mismatch}};
}

ReplayBuffer::ReplayBuffer(std::size_t capacity, int action_history_length)
    : capacity_(capacity), history_length_(action_history_length) {
  if (capacity == 0 || capacity >= kNone)
    throw std::invalid_argument("replay capacity " + std::to_string(capacity) + " out of range [1, " +
                                std::to_string(kNone - 1) + "]");
  if (action_history_length < 0 || action_history_length > 65535)
    throw std::invalid_argument("action history length " + std::to_string(action_history_length) +
                                " out of range [0, 65535]");
  states_.resize(capacity * kStateSize);
  slots_.resize(capacity);
  initial_history_actions_.resize(capacity);
  sampleable_position_.resize(capacity, kNone);
  sampleable_.reserve(capacity);
}

ReplayBuffer ReplayBuffer::from_config(const config::RunConfig& config) {
  return ReplayBuffer(static_cast<std::size_t>(config.td3().replay_capacity()),
                      static_cast<int>(config.environment().action_history_length()));
}

namespace detail {

void* allocate_large(std::size_t bytes) {
  constexpr std::size_t kLargePage = std::size_t{2} << 20, kCacheLine = 64;
  const std::size_t alignment = bytes >= kLargePage ? kLargePage : kCacheLine;
  const std::size_t rounded = std::max((bytes + alignment - 1) / alignment * alignment, alignment);
  void* p = std::aligned_alloc(alignment, rounded);
  if (p == nullptr) throw std::bad_alloc();
  // Only a hint: without transparent huge pages the buffer works the same, a little slower.
  if (alignment == kLargePage) madvise(p, rounded, MADV_HUGEPAGE);
  return p;
}

void free_large(void* p) { std::free(p); }

}  // namespace detail

bool ReplayBuffer::reject(std::uint64_t& counter) {
  ++counter;
  return false;
}

bool ReplayBuffer::add(const StepRecord& step) {
  const bool final_step = step.terminated || step.truncated;
  if (!all_finite(step.actor_state) || !all_finite(step.critic_observation) || !all_finite(step.action) ||
      !std::isfinite(step.reward) || !std::isfinite(step.initial_history_action) ||
      (final_step && (!all_finite(step.next_actor_state) || !all_finite(step.next_critic_observation))))
    return reject(rejections_.non_finite);
  if (!std::all_of(step.action.begin(), step.action.end(), in_unit_range) ||
      !in_unit_range(step.initial_history_action))
    return reject(rejections_.action_out_of_range);
  if (step.terminated && step.truncated) return reject(rejections_.terminated_and_truncated);

  // Order within the stream: episodes rising, each from step 0 without gaps or repeats.
  const std::uint64_t key = (std::uint64_t{step.actor_id} << 32) | step.env_id;
  auto it = streams_.find(key);
  bool continues_episode = false;
  if (it != streams_.end()) {
    const Stream& s = it->second;
    if (step.episode_id < s.episode_id) return reject(rejections_.stale_episode);
    if (step.episode_id == s.episode_id) {
      if (step.step_in_episode < s.next_step) return reject(rejections_.step_repeat);
      if (!s.open) return reject(rejections_.step_after_episode_end);
      if (step.step_in_episode > s.next_step) return reject(rejections_.step_gap);
      if (step.initial_history_action != s.initial_history_action)
        return reject(rejections_.history_action_mismatch);
      continues_episode = true;
    }
  }
  if (!continues_episode && step.step_in_episode != 0) return reject(rejections_.episode_start_missing);
  if (it == streams_.end()) {
    it = streams_.emplace(key, Stream{}).first;
  } else if (!continues_episode && it->second.open) {
    ++episodes_cut_short_;
  }
  Stream& stream = it->second;

  const std::uint64_t sequence = total_added_;
  const std::size_t slot = slot_of(sequence);
  if (size_ == capacity_) evict(slot);

  // The predecessor is linked only while its slot still holds it (not yet overwritten).
  std::uint32_t predecessor = kNone;
  if (continues_episode && stream.has_last && sequence - stream.last_sequence < capacity_) {
    const std::size_t p = slot_of(stream.last_sequence);
    if (!(slots_[p].flags & (kTerminated | kTruncated)) && slots_[p].next == kNone)
      predecessor = static_cast<std::uint32_t>(p);
  }

  std::memcpy(&states_[slot * kStateSize], step.actor_state.data(), sizeof(float) * kActorState);
  std::memcpy(&states_[slot * kStateSize + kActorState], step.critic_observation.data(), sizeof(float) * kCritic);
  Slot& written = slots_[slot];
  written = Slot{};
  written.action = step.action;
  written.reward = step.reward;
  if (step.terminated) written.flags |= kTerminated;
  if (step.truncated) written.flags |= kTruncated;
  if (step.step_in_episode == 0) written.flags |= kEpisodeStart;
  written.history_steps = static_cast<std::uint16_t>(
      std::min<std::uint32_t>(step.step_in_episode, static_cast<std::uint32_t>(history_length_)));
  if (predecessor != kNone) {
    written.back = static_cast<std::uint32_t>((slot + capacity_ - predecessor) % capacity_);
    const Slot& p = slots_[predecessor];
    const int run_cap = std::clamp(history_length_, 1, 255);
    written.run = static_cast<std::uint8_t>(p.back == written.back ? std::min(p.run + 1, run_cap) : 1);
  }
  initial_history_actions_[slot] = step.initial_history_action;
  sampleable_position_[slot] = kNone;
  if (history_complete(slot)) written.flags |= kHistoryComplete;

  // This step is the predecessor's next observation.
  if (predecessor != kNone) {
    slots_[predecessor].next = static_cast<std::uint32_t>(slot);
    if (slots_[predecessor].flags & kHistoryComplete) insert_sampleable(predecessor);
  }
  if (final_step) {
    FinalState next_state;
    std::copy(step.next_actor_state.begin(), step.next_actor_state.end(), next_state.begin());
    std::copy(step.next_critic_observation.begin(), step.next_critic_observation.end(),
              next_state.begin() + kActorState);
    written.next = static_cast<std::uint32_t>(final_front_id_ + final_states_.size());
    final_states_.push_back(next_state);
    if (written.flags & kHistoryComplete) insert_sampleable(slot);
  }

  stream.episode_id = step.episode_id;
  stream.next_step = step.step_in_episode + 1;
  stream.open = !final_step;
  stream.has_last = true;
  stream.initial_history_action = step.initial_history_action;
  stream.last_sequence = sequence;
  ++total_added_;
  size_ = std::min<std::size_t>(size_ + 1, capacity_);
  return true;
}

// Steps max(0, t - H) .. t of the episode of the step in `slot` are all stored.
bool ReplayBuffer::history_complete(std::size_t slot) const {
  std::size_t current = slot;
  for (int k = 0; k < history_length_; ++k) {
    if (slots_[current].flags & kEpisodeStart) return true;
    const std::uint32_t previous = previous_slot(current);
    if (previous == kNone) return false;
    current = previous;
  }
  return true;
}

std::uint32_t ReplayBuffer::previous_slot(std::size_t slot) const {
  const std::uint32_t back = slots_[slot].back;
  if (back == 0) return kNone;
  return static_cast<std::uint32_t>(slot >= back ? slot - back : slot + capacity_ - back);
}

// Overwrites the oldest step: it leaves the buffer, and so do the next H steps of its episode,
// whose observations need its action.
void ReplayBuffer::evict(std::size_t slot) {
  remove_sampleable(slot);
  if (slots_[slot].flags & (kTerminated | kTruncated)) {
    final_states_.pop_front();
    ++final_front_id_;
    return;
  }
  std::uint32_t current = slots_[slot].next;
  if (current == kNone) return;
  slots_[current].back = 0;
  slots_[current].run = 0;
  for (int k = 0; k < history_length_ && current != kNone; ++k) {
    slots_[current].flags &= static_cast<std::uint8_t>(~kHistoryComplete);
    remove_sampleable(current);
    if (slots_[current].flags & (kTerminated | kTruncated)) break;
    current = slots_[current].next;
  }
}

void ReplayBuffer::insert_sampleable(std::size_t slot) {
  if (sampleable_position_[slot] != kNone) return;
  sampleable_position_[slot] = static_cast<std::uint32_t>(sampleable_.size());
  sampleable_.push_back(static_cast<std::uint32_t>(slot));
}

// Swap-with-last keeps sampleable_ dense, so a uniform index is a uniform transition.
void ReplayBuffer::remove_sampleable(std::size_t slot) {
  const std::uint32_t position = sampleable_position_[slot];
  if (position == kNone) return;
  const std::uint32_t last = sampleable_.back();
  sampleable_[position] = last;
  sampleable_position_[last] = position;
  sampleable_.pop_back();
  sampleable_position_[slot] = kNone;
}

void ReplayBuffer::resize_batch(std::size_t batch_size, Batch& out) const {
  const auto b = static_cast<Eigen::Index>(batch_size);
  const Eigen::Index rows = actor_observation_size();
  if (out.actor_observation.rows() != rows || out.actor_observation.cols() != b) out.actor_observation.resize(rows, b);
  if (out.critic_observation.rows() != kCritic || out.critic_observation.cols() != b)
    out.critic_observation.resize(kCritic, b);
  if (out.action.rows() != kAction || out.action.cols() != b) out.action.resize(kAction, b);
  if (out.reward.cols() != b) out.reward.resize(b);
  if (out.terminated.cols() != b) out.terminated.resize(b);
  if (out.truncated.cols() != b) out.truncated.resize(b);
  if (out.next_actor_observation.rows() != rows || out.next_actor_observation.cols() != b)
    out.next_actor_observation.resize(rows, b);
  if (out.next_critic_observation.rows() != kCritic || out.next_critic_observation.cols() != b)
    out.next_critic_observation.resize(kCritic, b);
}

// Rebuilds both observations of a block of transitions into columns first_column.. of `out`.
// Random slots miss the cache, and the history walk (a_{t-1}, then a_{t-2}, ...) follows links.
// So the lines a block needs first are fetched together, and the walks of the whole block
// advance in lockstep, one run of equally spaced predecessors per round: the misses of a round
// are independent and overlap instead of queueing one behind the other.
void ReplayBuffer::write_columns(const std::uint32_t* slots, std::size_t count, std::size_t first_column,
                                 Batch& out) const {
  const int H = history_length_;
  const auto rows = static_cast<std::size_t>(actor_observation_size());
  auto prefetch_state = [this](std::size_t slot) {
    const char* p = reinterpret_cast<const char*>(&states_[slot * kStateSize]);
    for (std::size_t line = 0; line < kStateSize * sizeof(float); line += 64) __builtin_prefetch(p + line);
  };
  for (std::size_t k = 0; k < count; ++k) {
    __builtin_prefetch(&slots_[slots[k]]);
    prefetch_state(slots[k]);
  }

  // obs_t's state, the action, reward and flags; the next state is fetched meanwhile.
  std::array<std::uint32_t, kSampleBlock> walk;  // the step whose predecessor comes next
  std::array<int, kSampleBlock> missing;         // history slots not yet filled (from the newest)
  std::array<int, kSampleBlock> needed;          // previous steps still to copy
  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t slot = slots[k], column = first_column + k;
    const Slot& step = slots_[slot];
    if (!(step.flags & (kTerminated | kTruncated))) prefetch_state(step.next);
    float* observation = out.actor_observation.data() + column * rows;
    const float* state = &states_[slot * kStateSize];
    std::memcpy(observation, state, sizeof(float) * kActorState);
    std::memcpy(out.critic_observation.data() + column * kCritic, state + kActorState, sizeof(float) * kCritic);
    std::memcpy(out.action.data() + column * kAction, step.action.data(), sizeof(float) * kAction);
    const auto c = static_cast<Eigen::Index>(column);
    out.reward[c] = step.reward;
    out.terminated[c] = (step.flags & kTerminated) ? 1.0f : 0.0f;
    out.truncated[c] = (step.flags & kTruncated) ? 1.0f : 0.0f;
    walk[k] = static_cast<std::uint32_t>(slot);
    missing[k] = H;
    needed[k] = step.history_steps;
  }

  // obs_t history slot j holds a_{t-H+j}: the history_steps previous steps of the episode,
  // newest first, one run of equally spaced slots per round (a sampleable step has all of them
  // stored, so every run it meets is intact).
  for (bool any = true; any;) {
    any = false;
    for (std::size_t k = 0; k < count; ++k) {
      if (needed[k] == 0) continue;
      const Slot& current = slots_[walk[k]];
      const int n = std::min<int>(current.run, needed[k]);
      if (n == 0) {
        needed[k] = 0;
        continue;
      }
      float* history = out.actor_observation.data() + (first_column + k) * rows + kActorState;
      const std::size_t back = current.back;
      std::size_t source = walk[k];
      for (int i = 1; i <= n; ++i) {
        source = source >= back ? source - back : source + capacity_ - back;
        std::memcpy(history + (missing[k] - i) * kAction, slots_[source].action.data(), sizeof(float) * kAction);
      }
      missing[k] -= n;
      needed[k] -= n;
      walk[k] = static_cast<std::uint32_t>(source);
      any = true;
    }
  }

  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t slot = slots[k], column = first_column + k;
    const Slot& step = slots_[slot];
    // Slots before the episode start hold its initial history action (FACTS section 2).
    float* history = out.actor_observation.data() + column * rows + kActorState;
    std::fill(history, history + missing[k] * kAction, initial_history_actions_[slot]);

    // obs_{t+1}: the next state, and the history shifted by one with a_t as the newest slot.
    const float* next_state;
    if (step.flags & (kTerminated | kTruncated)) {
      const std::uint32_t offset = step.next - static_cast<std::uint32_t>(final_front_id_);
      next_state = final_states_[offset].data();
    } else {
      next_state = &states_[static_cast<std::size_t>(step.next) * kStateSize];
    }
    float* next_observation = out.next_actor_observation.data() + column * rows;
    std::memcpy(next_observation, next_state, sizeof(float) * kActorState);
    std::memcpy(out.next_critic_observation.data() + column * kCritic, next_state + kActorState,
                sizeof(float) * kCritic);
    if (H > 0) {
      float* next_history = next_observation + kActorState;
      std::memcpy(next_history, history + kAction, sizeof(float) * kAction * static_cast<std::size_t>(H - 1));
      std::memcpy(next_history + (H - 1) * kAction, step.action.data(), sizeof(float) * kAction);
    }
  }
}

void ReplayBuffer::sample(std::size_t batch_size, Rng& rng, Batch& out) const {
  if (sampleable_.empty())
    throw std::logic_error("replay buffer has no sampleable transition (" + std::to_string(size_) +
                           " steps stored)");
  resize_batch(batch_size, out);
  const std::uint64_t n = sampleable_.size();
  std::array<std::uint32_t, kSampleBlock> block;
  for (std::size_t first = 0; first < batch_size; first += kSampleBlock) {
    const std::size_t count = std::min(kSampleBlock, batch_size - first);
    for (std::size_t k = 0; k < count; ++k) {
      block[k] = static_cast<std::uint32_t>(rng.uniform_index(n));
      __builtin_prefetch(&sampleable_[block[k]]);
    }
    for (std::size_t k = 0; k < count; ++k) block[k] = sampleable_[block[k]];
    write_columns(block.data(), count, first, out);
  }
}

void ReplayBuffer::gather(std::span<const std::size_t> sampleable_positions, Batch& out) const {
  for (std::size_t position : sampleable_positions)
    if (position >= sampleable_.size())
      throw std::out_of_range("replay gather position " + std::to_string(position) + " >= sampleable " +
                              std::to_string(sampleable_.size()));
  resize_batch(sampleable_positions.size(), out);
  std::array<std::uint32_t, kSampleBlock> block;
  for (std::size_t first = 0; first < sampleable_positions.size(); first += kSampleBlock) {
    const std::size_t count = std::min(kSampleBlock, sampleable_positions.size() - first);
    for (std::size_t k = 0; k < count; ++k) block[k] = sampleable_[sampleable_positions[first + k]];
    write_columns(block.data(), count, first, out);
  }
}

std::size_t ReplayBuffer::memory_bytes() const {
  return sizeof(*this) + states_.capacity() * sizeof(float) + slots_.capacity() * sizeof(Slot) +
         initial_history_actions_.capacity() * sizeof(float) +
         (sampleable_position_.capacity() + sampleable_.capacity()) * sizeof(std::uint32_t) +
         final_states_.size() * sizeof(FinalState) +
         streams_.size() * (sizeof(Stream) + sizeof(std::uint64_t) + 4 * sizeof(void*));
}

void ReplayBuffer::clear() {
  size_ = 0;
  total_added_ = 0;
  sampleable_.clear();
  final_states_.clear();
  final_front_id_ = 0;
  streams_.clear();
  rejections_ = RejectionCounts{};
  episodes_cut_short_ = 0;
}

// Layout: magic, version, shape and counters; the per-slot arrays of the stored slots; the
// sampleable set in its order; the final states; the streams; a trailer.
void ReplayBuffer::save(const std::function<void(const void* data, std::size_t bytes)>& write_chunk) const {
  FrameWriter writer(write_chunk);
  writer.put(kMagic, sizeof(kMagic));
  writer.put_value(kFormatVersion);
  writer.put_value(static_cast<std::uint32_t>(history_length_));
  writer.put_value(static_cast<std::uint64_t>(capacity_));
  writer.put_value(static_cast<std::uint64_t>(size_));
  writer.put_value(total_added_);
  writer.put_value(final_front_id_);
  writer.put_value(static_cast<std::uint64_t>(final_states_.size()));
  writer.put_value(static_cast<std::uint64_t>(sampleable_.size()));
  writer.put_value(static_cast<std::uint64_t>(streams_.size()));
  writer.put_value(episodes_cut_short_);
  writer.put_value(static_cast<std::uint32_t>(rejection_fields(rejections_).size()));
  for (const std::uint64_t* count : rejection_fields(rejections_)) writer.put_value(*count);

  put_array(writer, states_, size_ * kStateSize);
  put_array(writer, slots_, size_);
  put_array(writer, initial_history_actions_, size_);
  put_array(writer, sampleable_position_, size_);
  put_array(writer, sampleable_, sampleable_.size());
  for (const FinalState& state : final_states_) writer.put(state.data(), sizeof(FinalState));
  for (const auto& [key, s] : streams_) {
    writer.put_value(key);
    writer.put_value(s.episode_id);
    writer.put_value(s.next_step);
    writer.put_value(static_cast<std::uint8_t>(s.open));
    writer.put_value(static_cast<std::uint8_t>(s.has_last));
    writer.put_value(s.initial_history_action);
    writer.put_value(s.last_sequence);
  }
  writer.put(kTrailer, sizeof(kTrailer));
  writer.flush();
}

void ReplayBuffer::load(const std::function<std::size_t(void* data, std::size_t bytes)>& read_exact) {
  clear();
  try {
    load_unchecked(read_exact);
  } catch (...) {
    clear();
    throw;
  }
}

// Reads straight into the per-slot arrays, then checks every index so that no later add() or
// sample() can step outside them, whatever the bytes were.
void ReplayBuffer::load_unchecked(const std::function<std::size_t(void* data, std::size_t bytes)>& read_exact) {
  FrameReader reader(read_exact);
  char magic[sizeof(kMagic)];
  reader.get(magic, sizeof(magic), "header");
  if (std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) corrupt("not a replay buffer checkpoint (bad magic)");
  const auto version = reader.get_value<std::uint32_t>("header");
  if (version != kFormatVersion)
    corrupt("format version " + std::to_string(version) + ", this build reads " + std::to_string(kFormatVersion));
  const auto history_length = reader.get_value<std::uint32_t>("header");
  const auto capacity = reader.get_value<std::uint64_t>("header");
  if (history_length != static_cast<std::uint32_t>(history_length_) || capacity != capacity_)
    throw std::runtime_error("replay checkpoint has capacity " + std::to_string(capacity) +
                             " and action history length " + std::to_string(history_length) +
                             ", this buffer " + std::to_string(capacity_) + " and " +
                             std::to_string(history_length_));
  const auto size = reader.get_value<std::uint64_t>("header");
  const auto total_added = reader.get_value<std::uint64_t>("header");
  const auto final_front_id = reader.get_value<std::uint64_t>("header");
  const auto final_count = reader.get_value<std::uint64_t>("header");
  const auto sampleable_count = reader.get_value<std::uint64_t>("header");
  const auto stream_count = reader.get_value<std::uint64_t>("header");
  const auto episodes_cut_short = reader.get_value<std::uint64_t>("header");
  const auto reasons = reader.get_value<std::uint32_t>("header");
  if (size != std::min<std::uint64_t>(total_added, capacity_))
    corrupt("size " + std::to_string(size) + " with " + std::to_string(total_added) + " steps added");
  if (final_count > size || sampleable_count > size)
    corrupt(std::to_string(final_count) + " final states and " + std::to_string(sampleable_count) +
            " sampleable transitions for " + std::to_string(size) + " steps");
  RejectionCounts rejections;
  if (reasons != rejection_fields(rejections).size())
    corrupt(std::to_string(reasons) + " rejection reasons, expected " +
            std::to_string(rejection_fields(rejections).size()));
  for (std::uint64_t* counter : rejection_fields(rejections)) *counter = reader.get_value<std::uint64_t>("header");

  const auto n = static_cast<std::size_t>(size);
  get_array(reader, states_, n * kStateSize, "states");
  get_array(reader, slots_, n, "steps");
  get_array(reader, initial_history_actions_, n, "initial history actions");
  get_array(reader, sampleable_position_, n, "sampleable positions");
  sampleable_.resize(static_cast<std::size_t>(sampleable_count));
  get_array(reader, sampleable_, sampleable_.size(), "sampleable set");
  for (std::uint64_t i = 0; i < final_count; ++i) {
    FinalState state;
    reader.get(state.data(), sizeof(FinalState), "final states");
    final_states_.push_back(state);
  }
  for (std::uint64_t i = 0; i < stream_count; ++i) {
    const auto key = reader.get_value<std::uint64_t>("streams");
    Stream s;
    s.episode_id = reader.get_value<std::uint64_t>("streams");
    s.next_step = reader.get_value<std::uint32_t>("streams");
    s.open = reader.get_value<std::uint8_t>("streams") != 0;
    s.has_last = reader.get_value<std::uint8_t>("streams") != 0;
    s.initial_history_action = reader.get_value<float>("streams");
    s.last_sequence = reader.get_value<std::uint64_t>("streams");
    if (s.has_last && s.last_sequence >= total_added) corrupt("stream last step beyond the steps added");
    if (!streams_.emplace(key, s).second) corrupt("stream listed twice");
  }
  char trailer[sizeof(kTrailer)];
  reader.get(trailer, sizeof(trailer), "trailer");
  if (std::memcmp(trailer, kTrailer, sizeof(kTrailer)) != 0 || !reader.at_frame_end())
    corrupt("bad trailer");

  // Structure: links inside the stored slots, final states referenced in arrival order, the
  // sampleable set a bijection with the slots that say they are in it.
  const std::size_t oldest = size < capacity_ ? 0 : slot_of(total_added);
  std::uint64_t final_seen = 0;
  std::size_t in_set = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t slot = (oldest + k) % capacity_;
    const Slot& step = slots_[slot];
    const std::uint8_t flags = step.flags;
    if (flags & ~(kTerminated | kTruncated | kEpisodeStart | kHistoryComplete)) corrupt("unknown step flags");
    if ((flags & kTerminated) && (flags & kTruncated)) corrupt("step both terminated and truncated");
    if (step.back >= n || (step.back != 0 && previous_slot(slot) >= n) || step.history_steps > history_length_)
      corrupt("previous link outside the stored steps");
    if (flags & (kTerminated | kTruncated)) {
      if (step.next != static_cast<std::uint32_t>(final_front_id + final_seen)) corrupt("final state out of order");
      ++final_seen;
    } else if (step.next != kNone && step.next >= n) {
      corrupt("next link outside the stored steps");
    }
    const std::uint32_t position = sampleable_position_[slot];
    if (position != kNone) {
      if (position >= sampleable_.size() || sampleable_[position] != slot) corrupt("sampleable set inconsistent");
      if (!(flags & (kTerminated | kTruncated)) && step.next == kNone) corrupt("sampleable step without next");
      ++in_set;
    }
  }
  if (final_seen != final_count) corrupt("final state count does not match the final steps");
  if (in_set != sampleable_.size()) corrupt("sampleable set inconsistent");

  size_ = n;
  total_added_ = total_added;
  final_front_id_ = final_front_id;
  episodes_cut_short_ = episodes_cut_short;
  rejections_ = rejections;
}

}  // namespace l2f::learner
