// Move-only owners of Cyclone DDS entities (participant, topic, writer, reader, read condition,
// guard condition, waitset): the destructor deletes the entity (and with it its children), every
// call's return code goes through check(). Waiting is done on waitsets, never by sleep-polling.
#pragma once

#include <dds/dds.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <span>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>

#include "l2f/dds/error.hpp"
#include "l2f/dds/qos.hpp"

namespace l2f::dds {

// A DDS entity handle with unique ownership. An empty owner holds handle 0.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) noexcept : handle_(handle) {}
  ~Entity();
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& other) noexcept;
  Entity& operator=(Entity&& other) noexcept;

  dds_entity_t get() const noexcept { return handle_; }
  explicit operator bool() const noexcept { return handle_ > 0; }
  // Deletes the entity now (idempotent).
  void reset() noexcept;

 private:
  dds_entity_t handle_ = 0;
};

// A domain participant. Creating one first makes sure CYCLONEDDS_URI names a configuration
// (ensure_cyclonedds_uri, l2f/dds/config.hpp), so Cyclone never starts with its default.
class Participant : public Entity {
 public:
  explicit Participant(dds_domainid_t domain_id);
};

class Topic : public Entity {
 public:
  // descriptor: the idlc-generated <Type>_desc. Topic names follow l2f/idl/topics.hpp.
  Topic(const Participant& participant, const dds_topic_descriptor_t& descriptor, const std::string& name,
        const Qos& qos);
};

class Writer : public Entity {
 public:
  Writer(const Participant& participant, const Topic& topic, const Qos& qos);
  // Publishes one sample (a pointer to the generated C type). Throws DdsError; with a reliable
  // writer whose history is full that is DDS_RETCODE_TIMEOUT after max_blocking_time.
  void write(const void* sample) const;
  // As write(), stamping the sample with source_timestamp [ns since the Unix epoch, dds_time()].
  void write(const void* sample, dds_time_t source_timestamp) const;
  // As write(), but returns false instead of throwing on DDS_RETCODE_TIMEOUT (back-pressure).
  bool try_write(const void* sample) const;
  // Readers currently matched.
  std::uint32_t matched_readers() const;
  // Blocks until every matched reliable reader acknowledged what was written, or the timeout
  // passes; returns whether they did.
  bool wait_for_acks(std::chrono::milliseconds timeout) const;
  // Blocks (waitset on the publication-matched status) until at least `count` readers match or
  // the timeout passes; returns whether they matched.
  bool wait_for_readers(std::uint32_t count, std::chrono::nanoseconds timeout) const;
  // Blocks until every sample written is acknowledged by all matched reliable readers; returns
  // false on timeout.
  bool wait_for_acknowledgments(std::chrono::nanoseconds timeout) const;
};

class Reader : public Entity {
 public:
  Reader(const Participant& participant, const Topic& topic, const Qos& qos);

  // Takes up to kMaxBatch samples on loan and calls on_sample(const T& sample,
  // const dds_sample_info_t& info) for each one with valid data; returns how many valid samples
  // it passed on. T is the generated C type of the topic. The loan is returned even if
  // on_sample throws.
  static constexpr std::size_t kMaxBatch = 64;
  template <typename T, typename OnSample>
  std::size_t take_each(OnSample&& on_sample) const;
  // As take_each, repeated until a take finds fewer than kMaxBatch samples: the reader is then
  // empty (what lowering a ReaderListener's arrival flag must be followed by). Returns the valid
  // samples passed on.
  template <typename T, typename OnSample>
  std::size_t take_all(OnSample&& on_sample) const;

  // Writers currently matched.
  std::uint32_t matched_writers() const;
  // Blocks until at least `count` writers match or the timeout passes.
  bool wait_for_writers(std::uint32_t count, std::chrono::nanoseconds timeout) const;
  // The GUIDs of the matched writer `publication` (a sample's
  // dds_sample_info_t::publication_handle) and of the DDS participant that owns it; nullopt when
  // it is not matched (any more). A handle is local to this reader, a GUID is the writer's own.
  struct WriterGuid {
    std::array<unsigned char, 16> writer{};
    std::array<unsigned char, 16> participant{};
    // The participant GUID as 32 hex digits.
    std::string participant_hex() const;
  };
  std::optional<WriterGuid> writer_guid(dds_instance_handle_t publication) const;
  // writer_guid's participant as hex; empty when not matched.
  std::string writer_participant(dds_instance_handle_t publication) const;

 private:
  // One dds_take of up to kMaxBatch samples on loan, on_sample called for each valid one:
  // {valid samples passed on, samples taken}.
  template <typename T, typename OnSample>
  std::pair<std::size_t, std::size_t> take_batch(OnSample& on_sample) const;
  // Returns a loan taken by dds_take (used by take_batch's guard).
  void return_loan(void** samples, std::int32_t count) const noexcept;
};

// The listener of a reader (Cyclone holds one per entity, so both of its uses share it; l2f's
// readers have no other). Destroy it before its reader (declare it after): removing the listener
// waits for a call in progress. Read conditions and waitsets on the reader work as before (they
// follow sample states, not the statuses the listener consumes).
// - Arrivals (DATA_AVAILABLE): a flag raised by Cyclone's delivery thread whenever a sample
//   reaches the reader, so that a loop polling the reader can skip dds_take while nothing came:
//   a take of an empty reader costs several locks (about a fifth of an actor's CPU time when it
//   polled its policy and run-configuration readers every step: perf of a paper run, README's
//   performance section). Raised at first: samples may have arrived before the listener was set.
// - Writer GUIDs (SUBSCRIPTION_MATCHED): each writer's GUIDs recorded as it matches, so that a
//   sample is named by its writer also when it is taken after the writer is gone:
//   Reader::writer_guid knows only the writers matched now, and an actor's last batch is often
//   taken after the actor waited for its acknowledgement and exited (a rediscovered writer's
//   first batch too, after a cut link), a learner's final policy after the learner exited (a
//   late evaluator's first take). Writers no longer matched are remembered, the oldest
//   forgotten first beyond `remembered_writers`.
class ReaderListener {
 public:
  struct Uses {
    bool arrivals = true;
    bool writer_guids = true;
    std::size_t remembered_writers = 4096;
  };
  ReaderListener(const Reader& reader, Uses uses);
  ~ReaderListener();
  ReaderListener(const ReaderListener&) = delete;
  ReaderListener& operator=(const ReaderListener&) = delete;

  // Whether a sample may have arrived since the last call; lowers the flag. Lower it before
  // taking, so that a sample arriving during the take raises it again. Always true without
  // Uses::arrivals.
  bool lower() noexcept { return !uses_.arrivals || raised_.exchange(false, std::memory_order_acq_rel); }
  // The GUIDs of writer `publication` (a sample's dds_sample_info_t::publication_handle):
  // recorded, or matched now; nullopt for a writer never seen matched (without
  // Uses::writer_guids: Reader::writer_guid, the writers matched now).
  std::optional<Reader::WriterGuid> writer_guid(dds_instance_handle_t publication);
  // writer_guid's participant as 32 hex digits; empty for a writer never seen matched.
  std::string writer_participant(dds_instance_handle_t publication);

 private:
  static void on_data_available(dds_entity_t reader, void* self);
  static void on_subscription_matched(dds_entity_t reader, dds_subscription_matched_status_t status, void* self);
  // Records every writer matched now that is not recorded yet.
  void record_matched();
  // Caller holds mutex_.
  void remember_locked(dds_instance_handle_t publication, const Reader::WriterGuid& guid);

  const Reader& reader_;
  const Uses uses_;
  std::atomic<bool> raised_{true};
  std::mutex mutex_;
  std::unordered_map<dds_instance_handle_t, Reader::WriterGuid> guids_;
  std::deque<dds_instance_handle_t> order_;  // recording order, for forgetting the oldest
};

// Triggers while the reader holds samples in the given states (default: any unread data).
class ReadCondition : public Entity {
 public:
  explicit ReadCondition(const Reader& reader, std::uint32_t mask = DDS_ANY_STATE);
};

// A condition the program triggers itself, e.g. to wake a waiting thread on shutdown.
class GuardCondition : public Entity {
 public:
  explicit GuardCondition(const Participant& participant);
  void trigger() const;
  void clear() const;
  bool triggered() const;
};

class WaitSet : public Entity {
 public:
  explicit WaitSet(const Participant& participant);
  // Attaches a condition (or an entity whose status mask is set); `token` comes back from wait().
  void attach(const Entity& condition, dds_attach_t token) const;
  void detach(const Entity& condition) const;
  // Blocks until an attached condition triggers or the timeout passes; writes the tokens of the
  // triggered conditions into `triggered` (as many as fit) and returns how many triggered (0 on
  // timeout).
  std::size_t wait(std::chrono::nanoseconds timeout, std::span<dds_attach_t> triggered) const;
  // As above, without reporting which conditions triggered.
  std::size_t wait(std::chrono::nanoseconds timeout) const;
};

// dds_duration_t of a std::chrono duration; negative and huge ones saturate to DDS_INFINITY.
dds_duration_t to_dds_duration(std::chrono::nanoseconds duration) noexcept;

template <typename T, typename OnSample>
std::size_t Reader::take_each(OnSample&& on_sample) const {
  return take_batch<T>(on_sample).first;
}

template <typename T, typename OnSample>
std::size_t Reader::take_all(OnSample&& on_sample) const {
  std::size_t valid = 0;
  for (;;) {
    const auto [passed, taken] = take_batch<T>(on_sample);
    valid += passed;
    if (taken < kMaxBatch) return valid;
  }
}

template <typename T, typename OnSample>
std::pair<std::size_t, std::size_t> Reader::take_batch(OnSample& on_sample) const {
  std::array<void*, kMaxBatch> samples{};
  std::array<dds_sample_info_t, kMaxBatch> infos;
  const auto taken = check(dds_take(get(), samples.data(), infos.data(), kMaxBatch, kMaxBatch), "dds_take");
  struct LoanGuard {
    const Reader& reader;
    void** samples;
    std::int32_t count;
    ~LoanGuard() { reader.return_loan(samples, count); }
  } guard{*this, samples.data(), taken};
  std::size_t valid = 0;
  for (std::int32_t i = 0; i < taken; ++i) {
    if (!infos[static_cast<std::size_t>(i)].valid_data) continue;
    on_sample(*static_cast<const T*>(samples[static_cast<std::size_t>(i)]), infos[static_cast<std::size_t>(i)]);
    ++valid;
  }
  return {valid, static_cast<std::size_t>(taken)};
}

}  // namespace l2f::dds
