// Compact replay buffer (see replay_buffer.hpp for what is stored and what is sampleable).
#include "l2f/learner/replay_buffer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>
#include <stdexcept>
#include <string>

#include <sys/mman.h>

#include "checkpoint.pb.h"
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

constexpr std::uint32_t kFormatVersion = 2;
// Entries per record: about 4 MiB each (a slot is 240 bytes serialized, a final state 192).
constexpr std::size_t kSlotsPerRecord = 16384;
constexpr std::size_t kIndicesPerRecord = 1 << 20;
constexpr std::size_t kFinalStatesPerRecord = 20000;
constexpr std::size_t kStreamsPerRecord = 65536;

[[noreturn]] void corrupt(const std::string& message) {
  throw std::runtime_error("replay checkpoint corrupt: " + message);
}

}  // namespace

namespace {
// Each reason's name and counter.
constexpr std::array<std::pair<const char*, std::uint64_t RejectionCounts::*>, 9> kReasons{{
    {"non_finite", &RejectionCounts::non_finite},
    {"action_out_of_range", &RejectionCounts::action_out_of_range},
    {"terminated_and_truncated", &RejectionCounts::terminated_and_truncated},
    {"episode_start_missing", &RejectionCounts::episode_start_missing},
    {"step_gap", &RejectionCounts::step_gap},
    {"step_repeat", &RejectionCounts::step_repeat},
    {"step_after_episode_end", &RejectionCounts::step_after_episode_end},
    {"stale_episode", &RejectionCounts::stale_episode},
    {"history_action_mismatch", &RejectionCounts::history_action_mismatch},
}};
}  // namespace

bool RejectionCounts::set(const std::string& reason, std::uint64_t count) {
  for (const auto& [name, counter] : kReasons)
    if (reason == name) {
      this->*counter = count;
      return true;
    }
  return false;
}

std::uint64_t RejectionCounts::total() const {
  std::uint64_t sum = 0;
  for (const auto& [name, counter] : kReasons) sum += this->*counter;
  return sum;
}

std::map<std::string, std::uint64_t> RejectionCounts::as_map() const {
  std::map<std::string, std::uint64_t> counts;
  for (const auto& [name, counter] : kReasons) counts[name] = this->*counter;
  return counts;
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
  actions_.resize(capacity * kAction);
  initial_history_actions_.resize(capacity);
  sampleable_position_.resize(capacity, kNone);
  sampleable_.reserve(capacity);
}

ReplayBuffer::ReplayBuffer(const ReplayBuffer& source, StoredSlotsOnly)
    : capacity_(source.capacity_),
      history_length_(source.history_length_),
      states_(source.states_.begin(), source.states_.begin() + static_cast<std::ptrdiff_t>(source.size_ * kStateSize)),
      slots_(source.slots_.begin(), source.slots_.begin() + static_cast<std::ptrdiff_t>(source.size_)),
      actions_(source.actions_.begin(), source.actions_.begin() + static_cast<std::ptrdiff_t>(source.size_ * kAction)),
      initial_history_actions_(source.initial_history_actions_.begin(),
                               source.initial_history_actions_.begin() + static_cast<std::ptrdiff_t>(source.size_)),
      sampleable_position_(source.sampleable_position_.begin(),
                           source.sampleable_position_.begin() + static_cast<std::ptrdiff_t>(source.size_)),
      sampleable_(source.sampleable_),
      final_states_(source.final_states_),
      final_front_id_(source.final_front_id_),
      size_(source.size_),
      total_added_(source.total_added_),
      streams_(source.streams_),
      rejections_(source.rejections_),
      episodes_cut_short_(source.episodes_cut_short_) {}

ReplaySnapshot ReplayBuffer::snapshot() const {
  return ReplaySnapshot(std::unique_ptr<const ReplayBuffer>(new ReplayBuffer(*this, StoredSlotsOnly{})));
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

bool ReplayBuffer::populate_pages() const {
#ifndef MADV_POPULATE_WRITE
#define MADV_POPULATE_WRITE 23  // Linux 5.14 (include/uapi/asm-generic/mman-common.h)
#endif
  // madvise wants page-aligned ranges; allocate_large aligns the array to 2 MB.
  const std::size_t page = 4096;
  auto begin = reinterpret_cast<std::uintptr_t>(states_.data());
  const std::uintptr_t end = begin + states_.size() * sizeof(float);
  begin = (begin + page - 1) / page * page;
  if (end <= begin + page) return true;
  return madvise(reinterpret_cast<void*>(begin), (end - begin) / page * page, MADV_POPULATE_WRITE) == 0;
}

std::jthread populate_pages_in_background(const ReplayBuffer& replay) {
  if (replay.size() != 0) return {};
  return std::jthread([&replay] { replay.populate_pages(); });
}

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
  std::memcpy(&actions_[slot * kAction], step.action.data(), sizeof(float) * kAction);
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
    __builtin_prefetch(&actions_[slots[k] * kAction]);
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
    // Only a step less than H into its episode has history slots before the episode's start.
    if (step.history_steps < H) __builtin_prefetch(&initial_history_actions_[slot]);
    // The first run of the history walk below: its actions (one prefetch per cache line) and the
    // link where it ends are known now, so they arrive while the rest of the block is copied.
    const std::size_t first_run = std::min<std::size_t>(step.run, step.history_steps);
    if (first_run > 0) {
      std::size_t source = slot;
      std::uintptr_t previous_line = 0;
      for (std::size_t i = 1; i <= first_run; ++i) {
        source = source >= step.back ? source - step.back : source + capacity_ - step.back;
        const auto line = reinterpret_cast<std::uintptr_t>(&actions_[source * kAction]) >> 6;
        if (line != previous_line) __builtin_prefetch(&actions_[source * kAction]);
        previous_line = line;
      }
      __builtin_prefetch(&slots_[source]);
    }
    float* observation = out.actor_observation.data() + column * rows;
    const float* state = &states_[slot * kStateSize];
    std::memcpy(observation, state, sizeof(float) * kActorState);
    std::memcpy(out.critic_observation.data() + column * kCritic, state + kActorState, sizeof(float) * kCritic);
    std::memcpy(out.action.data() + column * kAction, &actions_[slot * kAction], sizeof(float) * kAction);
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
      const auto span = static_cast<std::size_t>(n);
      if (back == 1 && source >= span) {
        // Consecutive slots (a single stream): a_{t-n} .. a_{t-1} are one block of the array.
        source -= span;
        std::memcpy(history + (missing[k] - n) * kAction, &actions_[source * kAction], sizeof(float) * kAction * span);
      } else {
        for (int i = 1; i <= n; ++i) {
          source = source >= back ? source - back : source + capacity_ - back;
          std::memcpy(history + (missing[k] - i) * kAction, &actions_[source * kAction], sizeof(float) * kAction);
        }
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
    if (missing[k] > 0) std::fill(history, history + missing[k] * kAction, initial_history_actions_[slot]);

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
      std::memcpy(next_history + (H - 1) * kAction, &actions_[slot * kAction], sizeof(float) * kAction);
    }
  }
}

void ReplayBuffer::sample(std::size_t batch_size, Rng& rng, Batch& out) const {
  sample(batch_size, RecentDraw{}, rng, out);
}

void ReplayBuffer::sample(std::size_t batch_size, const RecentDraw& recent, Rng& rng, Batch& out) const {
  if (sampleable_.empty())
    throw std::logic_error("replay buffer has no sampleable transition (" + std::to_string(size_) +
                           " steps stored)");
  resize_batch(batch_size, out);
  const std::uint64_t n = sampleable_.size();
  const std::size_t recent_columns = recent.window_steps == 0 ? 0 : std::min(recent.columns, batch_size);
  const std::uint64_t window = std::min<std::uint64_t>(recent.window_steps, size_);
  // A sampleable slot among the newest `window` steps, or kNone after kRecentDrawAttempts misses.
  auto draw_recent = [&]() -> std::uint32_t {
    for (int attempt = 0; attempt < kRecentDrawAttempts; ++attempt) {
      const std::size_t slot = slot_of(total_added_ - 1 - rng.uniform_index(window));
      if (sampleable_position_[slot] != kNone) return static_cast<std::uint32_t>(slot);
    }
    return kNone;
  };
  std::array<std::uint32_t, kSampleBlock> block;
  std::array<bool, kSampleBlock> is_slot{};
  for (std::size_t first = 0; first < batch_size; first += kSampleBlock) {
    const std::size_t count = std::min(kSampleBlock, batch_size - first);
    for (std::size_t k = 0; k < count; ++k) {
      is_slot[k] = first + k < recent_columns && (block[k] = draw_recent()) != kNone;
      if (!is_slot[k]) {
        block[k] = static_cast<std::uint32_t>(rng.uniform_index(n));
        __builtin_prefetch(&sampleable_[block[k]]);
      }
    }
    for (std::size_t k = 0; k < count; ++k)
      if (!is_slot[k]) block[k] = sampleable_[block[k]];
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
         (actions_.capacity() + initial_history_actions_.capacity()) * sizeof(float) +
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

// Records (checkpoint.proto, ReplayRecord): the header, the per-slot arrays of slots 0 .. size - 1,
// the sampleable set in its order, the final states, the streams, the end.
void ReplayBuffer::save(const std::function<void(std::string& record)>& write_record) const {
  // One message per kind of record, cleared between records: a cleared repeated field keeps its
  // storage, so a 235 MB buffer is serialized through a few MB allocated once. Clearing the whole
  // record (its oneof) freed that storage each time, and a 1M-step save faulted in about 55,000
  // fresh pages (perf record -e page-faults on the learner; README, performance section).
  checkpoint::ReplayRecord record;
  std::string bytes;
  const auto emit = [&] {
    if (!record.SerializeToString(&bytes)) throw std::runtime_error("cannot serialize a replay record");
    write_record(bytes);
  };
  auto* h = record.mutable_header();
  h->set_format_version(kFormatVersion);
  h->set_action_history_length(static_cast<std::uint32_t>(history_length_));
  h->set_capacity(capacity_);
  h->set_size(size_);
  h->set_total_added(total_added_);
  h->set_final_front_id(final_front_id_);
  h->set_final_states(final_states_.size());
  h->set_sampleable(sampleable_.size());
  h->set_streams(streams_.size());
  h->set_episodes_cut_short(episodes_cut_short_);
  for (const auto& [reason, count] : rejections_.as_map()) {
    auto* entry = h->add_rejections();
    entry->set_reason(reason);
    entry->set_count(count);
  }
  emit();
  if (size_ > 0) {
    auto* c = record.mutable_slots();
    const int most = static_cast<int>(std::min(kSlotsPerRecord, size_));
    c->mutable_states()->Reserve(most * static_cast<int>(kStateSize));
    c->mutable_actions()->Reserve(most * kAction);
    for (auto* field : {c->mutable_rewards(), c->mutable_initial_history_actions()}) field->Reserve(most);
    for (auto* field : {c->mutable_flags(), c->mutable_back(), c->mutable_run(), c->mutable_history_steps(),
                        c->mutable_next(), c->mutable_sampleable_positions()})
      field->Reserve(most);
  }
  for (std::size_t first = 0; first < size_; first += kSlotsPerRecord) {
    const std::size_t n = std::min(kSlotsPerRecord, size_ - first);
    auto* c = record.mutable_slots();
    c->Clear();
    c->set_first_slot(first);
    c->mutable_states()->Add(states_.begin() + static_cast<std::ptrdiff_t>(first * kStateSize),
                             states_.begin() + static_cast<std::ptrdiff_t>((first + n) * kStateSize));
    for (std::size_t k = first; k < first + n; ++k) {
      const Slot& slot = slots_[k];
      for (std::size_t a = 0; a < kAction; ++a) c->add_actions(actions_[k * kAction + a]);
      c->add_rewards(slot.reward);
      c->add_flags(slot.flags);
      c->add_back(slot.back);
      c->add_run(slot.run);
      c->add_history_steps(slot.history_steps);
      c->add_next(slot.next);
      c->add_initial_history_actions(initial_history_actions_[k]);
      c->add_sampleable_positions(sampleable_position_[k]);
    }
    emit();
  }
  for (std::size_t first = 0; first < sampleable_.size(); first += kIndicesPerRecord) {
    const std::size_t n = std::min(kIndicesPerRecord, sampleable_.size() - first);
    auto* c = record.mutable_sampleable();
    c->Clear();
    c->set_first_position(first);
    c->mutable_slots()->Add(sampleable_.begin() + static_cast<std::ptrdiff_t>(first),
                            sampleable_.begin() + static_cast<std::ptrdiff_t>(first + n));
    emit();
  }
  for (std::size_t first = 0; first < final_states_.size(); first += kFinalStatesPerRecord) {
    const std::size_t n = std::min(kFinalStatesPerRecord, final_states_.size() - first);
    auto* c = record.mutable_final_states();
    c->Clear();
    for (std::size_t k = first; k < first + n; ++k)
      c->mutable_values()->Add(final_states_[k].begin(), final_states_[k].end());
    emit();
  }
  auto stream = streams_.begin();
  for (std::size_t first = 0; first < streams_.size(); first += kStreamsPerRecord) {
    auto* c = record.mutable_streams();
    c->Clear();
    for (std::size_t k = 0; k < kStreamsPerRecord && stream != streams_.end(); ++k, ++stream) {
      auto* out = c->add_streams();
      out->set_key(stream->first);
      out->set_episode_id(stream->second.episode_id);
      out->set_next_step(stream->second.next_step);
      out->set_open(stream->second.open);
      out->set_has_last(stream->second.has_last);
      out->set_initial_history_action(stream->second.initial_history_action);
      out->set_last_sequence(stream->second.last_sequence);
    }
    emit();
  }
  record.set_end(true);
  emit();
}

void ReplayBuffer::load(const std::function<std::optional<std::string_view>()>& next_record) {
  clear();
  try {
    load_records(next_record);
  } catch (...) {
    clear();
    throw;
  }
}

// Reads straight into the per-slot arrays, then checks every index so that no later add() or
// sample() can step outside them, whatever the records held.
void ReplayBuffer::load_records(const std::function<std::optional<std::string_view>()>& next_record) {
  checkpoint::ReplayRecord record;
  std::uint64_t records = 0;
  // The next record, which must hold `part`.
  const auto next = [&](checkpoint::ReplayRecord::PartCase part, const char* what) {
    const auto bytes = next_record();
    if (!bytes)
      throw std::runtime_error("replay checkpoint truncated: record " + std::to_string(records) + " (" + what +
                               ") is missing");
    if (!record.ParseFromArray(bytes->data(), static_cast<int>(bytes->size())))
      corrupt("record " + std::to_string(records) + " (" + what + ") does not parse");
    if (record.part_case() != part) corrupt("record " + std::to_string(records) + " is not the expected " + what);
    ++records;
  };
  next(checkpoint::ReplayRecord::kHeader, "header");
  const checkpoint::ReplayHeader h = record.header();
  if (h.format_version() != kFormatVersion)
    corrupt("format version " + std::to_string(h.format_version()) + ", this build reads " +
            std::to_string(kFormatVersion));
  if (h.action_history_length() != static_cast<std::uint32_t>(history_length_) || h.capacity() != capacity_)
    throw std::runtime_error("replay checkpoint has capacity " + std::to_string(h.capacity()) +
                             " and action history length " + std::to_string(h.action_history_length()) +
                             ", this buffer " + std::to_string(capacity_) + " and " +
                             std::to_string(history_length_));
  if (h.size() != std::min<std::uint64_t>(h.total_added(), capacity_))
    corrupt("size " + std::to_string(h.size()) + " with " + std::to_string(h.total_added()) + " steps added");
  if (h.final_states() > h.size() || h.sampleable() > h.size())
    corrupt(std::to_string(h.final_states()) + " final states and " + std::to_string(h.sampleable()) +
            " sampleable transitions for " + std::to_string(h.size()) + " steps");
  RejectionCounts rejections;
  if (static_cast<std::size_t>(h.rejections_size()) != kReasons.size())
    corrupt(std::to_string(h.rejections_size()) + " rejection reasons, expected " + std::to_string(kReasons.size()));
  std::set<std::string> reasons_seen;
  for (const auto& entry : h.rejections())
    if (!reasons_seen.insert(entry.reason()).second || !rejections.set(entry.reason(), entry.count()))
      corrupt("unknown or repeated rejection reason '" + entry.reason() + "'");

  const auto n = static_cast<std::size_t>(h.size());
  for (std::size_t first = 0; first < n;) {
    next(checkpoint::ReplayRecord::kSlots, "slots");
    const auto& c = record.slots();
    const auto k = static_cast<std::size_t>(c.flags_size());
    if (c.first_slot() != first || k == 0 || k > n - first) corrupt("slot records out of order");
    const auto sized = [k](int entries, std::size_t per_slot) { return static_cast<std::size_t>(entries) == k * per_slot; };
    if (!sized(c.states_size(), kStateSize) || !sized(c.actions_size(), kAction) || !sized(c.rewards_size(), 1) ||
        !sized(c.back_size(), 1) || !sized(c.run_size(), 1) || !sized(c.history_steps_size(), 1) ||
        !sized(c.next_size(), 1) || !sized(c.initial_history_actions_size(), 1) ||
        !sized(c.sampleable_positions_size(), 1))
      corrupt("slot record at slot " + std::to_string(first) + " has fields of different lengths");
    std::copy(c.states().begin(), c.states().end(), states_.begin() + static_cast<std::ptrdiff_t>(first * kStateSize));
    for (std::size_t i = 0; i < k; ++i) {
      Slot& slot = slots_[first + i];
      const auto j = static_cast<int>(i);
      for (int a = 0; a < kAction; ++a)
        actions_[(first + i) * kAction + static_cast<std::size_t>(a)] = c.actions(j * kAction + a);
      slot.reward = c.rewards(j);
      if (c.flags(j) > 0xFF || c.run(j) > 0xFF || c.history_steps(j) > 0xFFFF) corrupt("slot field out of range");
      slot.flags = static_cast<std::uint8_t>(c.flags(j));
      slot.back = c.back(j);
      slot.run = static_cast<std::uint8_t>(c.run(j));
      slot.history_steps = static_cast<std::uint16_t>(c.history_steps(j));
      slot.next = c.next(j);
      initial_history_actions_[first + i] = c.initial_history_actions(j);
      sampleable_position_[first + i] = c.sampleable_positions(j);
    }
    first += k;
  }
  sampleable_.reserve(static_cast<std::size_t>(h.sampleable()));
  while (sampleable_.size() < h.sampleable()) {
    next(checkpoint::ReplayRecord::kSampleable, "sampleable set");
    const auto& c = record.sampleable();
    if (c.first_position() != sampleable_.size() || c.slots_size() == 0 ||
        static_cast<std::uint64_t>(c.slots_size()) > h.sampleable() - sampleable_.size())
      corrupt("sampleable records out of order");
    sampleable_.insert(sampleable_.end(), c.slots().begin(), c.slots().end());
  }
  while (final_states_.size() < h.final_states()) {
    next(checkpoint::ReplayRecord::kFinalStates, "final states");
    const auto& values = record.final_states().values();
    const auto k = static_cast<std::size_t>(values.size()) / kStateSize;
    if (k == 0 || k * kStateSize != static_cast<std::size_t>(values.size()) ||
        k > h.final_states() - final_states_.size())
      corrupt("final-state record of " + std::to_string(values.size()) + " values");
    for (std::size_t i = 0; i < k; ++i) {
      FinalState state;
      std::copy(values.begin() + static_cast<int>(i * kStateSize), values.begin() + static_cast<int>((i + 1) * kStateSize),
                state.begin());
      final_states_.push_back(state);
    }
  }
  while (streams_.size() < h.streams()) {
    next(checkpoint::ReplayRecord::kStreams, "streams");
    const auto& list = record.streams().streams();
    if (list.empty() || static_cast<std::uint64_t>(list.size()) > h.streams() - streams_.size())
      corrupt("stream record of " + std::to_string(list.size()) + " streams");
    for (const auto& stored : list) {
      Stream s;
      s.episode_id = stored.episode_id();
      s.next_step = stored.next_step();
      s.open = stored.open();
      s.has_last = stored.has_last();
      s.initial_history_action = stored.initial_history_action();
      s.last_sequence = stored.last_sequence();
      if (s.has_last && s.last_sequence >= h.total_added()) corrupt("stream last step beyond the steps added");
      if (!streams_.emplace(stored.key(), s).second) corrupt("stream listed twice");
    }
  }
  next(checkpoint::ReplayRecord::kEnd, "end");
  if (!record.end()) corrupt("end record without its mark");
  if (next_record()) corrupt("a record after the end");
  const std::uint64_t total_added = h.total_added(), final_front_id = h.final_front_id();
  const std::uint64_t final_count = h.final_states();

  // Structure: links inside the stored slots, final states referenced in arrival order, the
  // sampleable set a bijection with the slots that say they are in it.
  const std::size_t oldest = n < capacity_ ? 0 : slot_of(total_added);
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
  episodes_cut_short_ = h.episodes_cut_short();
  rejections_ = rejections;
}

}  // namespace l2f::learner
