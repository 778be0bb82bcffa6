// Compact replay buffer of the learner: one record per environment step, observations rebuilt
// at sampling time (FACTS.md section 2 for the observation layout, section 4 for the capacity).
//
// Why compact: a transition with both full observations (146 + 30 values, twice) is ~1.4 kB, so
// 1,000,000 of them need ~1.4 GB. The action history part of an actor observation is the
// episode's previous actions, and the next observation of a step that does not end its episode
// is the next step of the same episode. So each step stores only its own 18 noisy actor-state
// values, 30 critic values, 4 action values, its reward and flags (~236 bytes with the links and
// the sampling index: 236 MB for 1,000,000 steps); a step that ends its episode (terminated or
// truncated) also stores its next state (18 + 30 values, 192 bytes) in a first-in first-out side
// queue, so memory grows with the number of episodes stored (0.4 MB for 500-step episodes).
//
// Steps arrive from many (actor_id, env_id) streams interleaved in any order; within a stream
// the steps of one episode arrive in order, episode after episode. When the buffer is full the
// oldest step is overwritten. A transition (step t of an episode) is sampleable exactly when
//   - its next observation is known: it ended its episode, or step t + 1 of the same episode is
//     stored (the last stored step of an episode cut short, e.g. by a lost actor, never is), and
//   - every action its two observations need is stored: steps max(0, t - H) .. t of the episode
//     are still in the buffer (after wrap-around the first H steps that survive of a partly
//     overwritten episode are not sampled, so a sample never has a wrong history).
// Every sampled transition equals what a buffer of full observations would return for it.
//
// Not thread-safe: add() and sample() of one buffer must not run at the same time.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "l2f/environment.hpp"
#include "l2f/step_record.hpp"
#include "l2f/rng.hpp"

namespace l2f::config {
class RunConfig;
}  // namespace l2f::config

namespace l2f::learner {

namespace detail {
// 64-byte aligned memory; from 2 MB up, 2 MB aligned with transparent huge pages requested.
void* allocate_large(std::size_t bytes);
void free_large(void* p);
}  // namespace detail


// A sampled minibatch, batch as matrix COLUMNS (column-major Eigen::MatrixXf), sized once per
// batch shape (no per-call allocation after the first).
struct Batch {
  Eigen::MatrixXf actor_observation;        // (18 + 4H) x B  (146 x B)
  Eigen::MatrixXf critic_observation;       // 30 x B
  Eigen::MatrixXf action;                   // 4 x B
  Eigen::RowVectorXf reward;                // 1 x B
  Eigen::RowVectorXf terminated;            // 1 x B, 1.0 if terminated (no bootstrap)
  Eigen::RowVectorXf truncated;             // 1 x B, 1.0 if truncated (bootstrapped)
  Eigen::MatrixXf next_actor_observation;   // 146 x B
  Eigen::MatrixXf next_critic_observation;  // 30 x B
};

// Why add() refused a record, one counter per reason.
struct RejectionCounts {
  std::uint64_t non_finite = 0;               // NaN or infinity in a value that is stored
  std::uint64_t action_out_of_range = 0;      // an action or initial history action outside [-1, 1]
  std::uint64_t terminated_and_truncated = 0; // both flags set (an episode ends one way)
  std::uint64_t episode_start_missing = 0;    // first step seen of an episode is not step 0
  std::uint64_t step_gap = 0;                 // step_in_episode beyond the next expected one
  std::uint64_t step_repeat = 0;              // step_in_episode already received
  std::uint64_t step_after_episode_end = 0;   // a step after the episode's final step
  std::uint64_t stale_episode = 0;            // episode_id below the stream's current episode
  std::uint64_t history_action_mismatch = 0;  // initial_history_action changed within an episode

  std::uint64_t total() const;
  // Reason name -> count, for metrics ("non_finite", "step_gap", ...).
  std::map<std::string, std::uint64_t> as_map() const;
  // Sets the counter of a reason named as in as_map; false for an unknown name.
  bool set(const std::string& reason, std::uint64_t count);
};

class ReplaySnapshot;

class ReplayBuffer {
 public:
  // capacity: stored steps (transitions), in [1, 2^32 - 2]; action_history_length H in [0, 65535].
  // Throws std::invalid_argument otherwise. Allocates every per-step array up front; the states'
  // pages (192 MB at 1M steps) are left unwritten, so the kernel clears each one when it is
  // first written, by add() or by populate_pages().
  ReplayBuffer(std::size_t capacity, int action_history_length = layout::kDefaultHistoryLength);
  // Has the kernel map and clear every page of the state array now, without writing it (Linux
  // MADV_POPULATE_WRITE; a no-op where that is missing). Safe beside add() and sample() on
  // other threads: the contents do not change. Clearing 192 MB takes about 0.3 s of one core on
  // the test machines (clear_page in perf), which the learner service spends while its actors
  // start (instead of before it can publish the run configuration) and l2f-train beside its
  // warm-up's simulation. Returns false where the kernel does not offer it (the pages are then
  // cleared as they are first written).
  bool populate_pages() const;
  // td3.replay_capacity and environment.action_history_length of a run configuration.
  static ReplayBuffer from_config(const config::RunConfig& config);
  // Hundreds of megabytes: moved, never copied by accident.
  ReplayBuffer(const ReplayBuffer&) = delete;
  ReplayBuffer& operator=(const ReplayBuffer&) = delete;
  ReplayBuffer(ReplayBuffer&&) = default;
  ReplayBuffer& operator=(ReplayBuffer&&) = default;

  // Appends one step; returns false (and counts the reason) for a malformed record: non-finite
  // values, out-of-order step for its episode (gap or repeat), etc. Never crashes. After a
  // rejected step the stream still expects the same step, so the rest of an episode with a gap
  // is rejected too (as step_gap) until the stream's next episode starts at step 0.
  bool add(const StepRecord& step);

  std::size_t size() const { return size_; }  // stored steps
  std::size_t sampleable() const { return sampleable_.size(); }  // transitions that can be sampled now
  std::size_t capacity() const { return capacity_; }
  std::uint64_t total_added() const { return total_added_; }  // accepted steps since construction
  int action_history_length() const { return history_length_; }
  int actor_observation_size() const { return layout::actor_observation_size(history_length_); }
  const RejectionCounts& rejections() const { return rejections_; }
  // Episodes left without a final step when their stream started a new episode (lost actor,
  // restarted environment): their last stored step is never sampled.
  std::uint64_t episodes_cut_short() const { return episodes_cut_short_; }

  // Uniform over sampleable transitions, with replacement (one rng.uniform_index per sample);
  // throws std::logic_error if none. Resizes `out` only when its shape differs.
  void sample(std::size_t batch_size, Rng& rng, Batch& out) const;
  // The first `recent.columns` columns drawn uniformly from the sampleable transitions among the
  // newest min(recent.window_steps, size()) stored steps (in arrival order), the rest as
  // sample() draws them (td3.recent_sample_fraction; README "Why seeds fail"). A recent column
  // draws a step of the window until it finds a sampleable one (uniform over those, by
  // rejection); after kRecentDrawAttempts misses in a row (a window of open episodes' last
  // steps, say) it is drawn as the rest are. recent.columns above batch_size counts as
  // batch_size. Deterministic for a given rng state.
  struct RecentDraw {
    std::size_t columns = 0;
    std::uint64_t window_steps = 0;
  };
  static constexpr int kRecentDrawAttempts = 64;
  void sample(std::size_t batch_size, const RecentDraw& recent, Rng& rng, Batch& out) const;
  // The transitions at these positions of the sampleable set, in [0, sampleable()) (its order is
  // internal; for exhaustive passes and tests); throws std::out_of_range otherwise.
  void gather(std::span<const std::size_t> sampleable_positions, Batch& out) const;

  // Serialization for checkpoints as a sequence of records, each one serialized
  // l2f.checkpoint.ReplayRecord (learner/proto/checkpoint.proto says their order) of about 4 MiB,
  // so that writing never doubles memory; the checkpoint file frames and checksums each one.
  // Exact: a restored buffer samples identically to the original with the same rng state, and
  // accepts the same further steps. `write_record` may take the record's bytes (move them out):
  // the next record is serialized into a fresh string.
  void save(const std::function<void(std::string& record)>& write_record) const;
  // next_record() returns the next record's bytes, nullopt after the last one. Throws
  // std::runtime_error with a clear message on missing, malformed or inconsistent records, or
  // on a checkpoint of another capacity or history length; the buffer is then left empty.
  // Every index read is checked, so no bytes can make a later add() or sample() step outside.
  void load(const std::function<std::optional<std::string_view>()>& next_record);
  std::size_t memory_bytes() const;  // bytes held, for reporting
  // A copy of what save() writes (the stored slots, not the whole capacity), for saving later
  // while this buffer goes on taking steps: memory copies only, a fraction of save()'s time.
  ReplaySnapshot snapshot() const;

 private:
  friend class ReplaySnapshot;
  // The snapshot's copy: `source`'s state with the per-slot arrays cut to its stored slots. Only
  // save() and memory_bytes() may be called on it. The tag tells it from the (deleted) copy
  // constructor.
  struct StoredSlotsOnly {};
  ReplayBuffer(const ReplayBuffer& source, StoredSlotsOnly);

  // Per-stream state for order checks and for linking an episode's steps.
  struct Stream {
    std::uint64_t episode_id = 0;
    std::uint32_t next_step = 0;    // step_in_episode the stream expects next
    bool open = false;              // the current episode has no final step yet
    bool has_last = false;          // last_sequence names a step of the current episode
    float initial_history_action = 0;
    std::uint64_t last_sequence = 0;  // total_added_ index of the episode's last stored step
  };
  // Next state of a step that ended its episode: 18 actor-state then 30 critic values.
  using FinalState = std::array<float, layout::kActorStateSize + layout::kCriticObservationSize>;

  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  static constexpr std::size_t kSampleBlock = 64;  // transitions whose memory is fetched together
  static constexpr std::size_t kStateSize = layout::kActorStateSize + layout::kCriticObservationSize;
  enum Flag : std::uint8_t {
    kTerminated = 1,
    kTruncated = 2,
    kEpisodeStart = 4,     // step 0 of its episode
    kHistoryComplete = 8,  // steps max(0, t - H) .. t of its episode are stored
  };

  std::size_t slot_of(std::uint64_t sequence) const { return static_cast<std::size_t>(sequence % capacity_); }
  bool reject(std::uint64_t& counter);
  void evict(std::size_t slot);
  bool history_complete(std::size_t slot) const;
  std::uint32_t previous_slot(std::size_t slot) const;  // kNone if the episode's previous step is not stored

  void insert_sampleable(std::size_t slot);
  void remove_sampleable(std::size_t slot);
  void resize_batch(std::size_t batch_size, Batch& out) const;
  void write_columns(const std::uint32_t* slots, std::size_t count, std::size_t first_column, Batch& out) const;
  void clear();
  void load_records(const std::function<std::optional<std::string_view>()>& next_record);

  std::size_t capacity_;
  int history_length_;

  // Per-slot arrays, slot = sequence % capacity: the links of a history walk in one 16-byte
  // Slot, the actions in an array of their own (the 32 actions of a single stream's history are
  // 8 consecutive cache lines, read with one copy), the states in theirs, 3 cache lines per step.
  struct Slot {
    // The episode's previous step is `back` slots before this one (modulo capacity); 0 if it is
    // not stored. `run`: the previous `run` steps are each `back` slots apart (capped at
    // min(H, 255)), so a history is read in one hop per run instead of one per step (a single
    // stream: one run; actors with round-robin environments: one per batch).
    std::uint32_t back = 0;
    // Slot of the episode's next step (kNone until it arrives); for a final step the id of its
    // FinalState in final_states_ (its position is id - final_front_id_, modulo 2^32).
    std::uint32_t next = kNone;
    float reward = 0;
    std::uint8_t flags = 0;
    std::uint8_t run = 0;
    std::uint16_t history_steps = 0;  // min(t, H): the episode's previous steps obs_t's history holds
  };
  static_assert(sizeof(Slot) == 16);
  // Allocates in 2 MB aligned pages and asks for transparent huge pages: random sampling over
  // ~230 MB otherwise misses the TLB on nearly every access.
  template <typename T>
  struct LargePageAllocator {
    using value_type = T;
    LargePageAllocator() = default;
    template <typename U>
    LargePageAllocator(const LargePageAllocator<U>&) {}
    T* allocate(std::size_t n) { return static_cast<T*>(detail::allocate_large(n * sizeof(T))); }
    // Default-initialization: resize() leaves plain values unwritten (types with default member
    // initializers still get them), so untouched pages stay unmapped.
    template <typename U>
    void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
      ::new (static_cast<void*>(p)) U;
    }
    template <typename U, typename... Args>
    void construct(U* p, Args&&... args) {
      ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
    void deallocate(T* p, std::size_t) { detail::free_large(p); }
    friend bool operator==(const LargePageAllocator&, const LargePageAllocator&) { return true; }
  };
  template <typename T>
  using LargeVector = std::vector<T, LargePageAllocator<T>>;

  LargeVector<float> states_;  // (48 x capacity): 18 noisy actor-state values, 30 critic values
  LargeVector<Slot> slots_;    // (capacity)
  LargeVector<float> actions_;  // (4 x capacity): a_t of each slot
  LargeVector<float> initial_history_actions_;            // (capacity)
  LargeVector<std::uint32_t> sampleable_position_;  // index into sampleable_, kNone if not sampleable

  LargeVector<std::uint32_t> sampleable_;  // slots of every sampleable transition
  std::deque<FinalState> final_states_;    // in arrival order, so eviction pops the front
  std::uint64_t final_front_id_ = 0;       // id of final_states_.front()

  std::size_t size_ = 0;
  std::uint64_t total_added_ = 0;
  std::map<std::uint64_t, Stream> streams_;  // key: actor_id << 32 | env_id
  RejectionCounts rejections_;
  std::uint64_t episodes_cut_short_ = 0;
};

// ReplayBuffer::snapshot's copy: saves exactly what the buffer's save() wrote when it was taken.
class ReplaySnapshot {
 public:
  void save(const std::function<void(std::string& record)>& write_record) const { copy_->save(write_record); }
  std::size_t memory_bytes() const { return copy_->memory_bytes(); }
  std::size_t size() const { return copy_->size(); }  // stored steps

 private:
  friend class ReplayBuffer;
  explicit ReplaySnapshot(std::unique_ptr<const ReplayBuffer> copy) : copy_(std::move(copy)) {}
  std::unique_ptr<const ReplayBuffer> copy_;
};

// ReplayBuffer::populate_pages on a thread of its own, for a buffer that holds no steps yet (a
// resumed one's pages are written already: nothing is started). The thread joins when the
// returned object goes.
std::jthread populate_pages_in_background(const ReplayBuffer& replay);

}  // namespace l2f::learner
