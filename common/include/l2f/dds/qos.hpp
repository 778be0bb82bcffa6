// Quality-of-service settings of the three kinds of l2f topic (DDS-NOTES "QoS"):
//   latest value          policy, run configuration: a late joiner gets the newest sample.
//   back-pressure stream  transitions: nothing dropped, a slow reader throttles the writer.
//   events                metrics, status: recent samples, no history for late joiners.
// Writers and readers of one topic use the same kind (RxO matching needs both sides to agree).
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstdint>

namespace l2f::dds {

// Owner of a dds_qos_t (copyable: copies the policies). Setters return *this to chain.
class Qos {
 public:
  Qos();
  ~Qos();
  Qos(const Qos& other);
  Qos& operator=(const Qos& other);
  Qos(Qos&& other) noexcept;
  Qos& operator=(Qos&& other) noexcept;

  // RELIABLE; a writer whose history is full blocks up to max_blocking in dds_write, which then
  // fails with DDS_RETCODE_TIMEOUT.
  Qos& reliable(std::chrono::nanoseconds max_blocking = std::chrono::milliseconds(100));
  Qos& best_effort();
  Qos& keep_last(std::int32_t depth);
  Qos& keep_all();
  Qos& volatile_durability();
  Qos& transient_local();
  // Per entity; DDS_LENGTH_UNLIMITED (-1) for no limit.
  Qos& resource_limits(std::int32_t max_samples, std::int32_t max_instances, std::int32_t max_samples_per_instance);
  // AUTOMATIC liveliness: readers see the writer's process as gone lease_duration after it dies.
  Qos& liveliness_automatic(std::chrono::nanoseconds lease_duration);
  // Data representation XCDR1 only (plain CDR), for @final types that ROS 2 reads:
  // rmw_cyclonedds_cpp writes and reads XCDR1, and a reader offering only XCDR2 would not match.
  Qos& xcdr1_data_representation();

  const dds_qos_t* get() const noexcept { return qos_; }

 private:
  dds_qos_t* qos_;
};

// RELIABLE + TRANSIENT_LOCAL + KEEP_LAST 1, for writer and reader alike (historical data reaches
// only reliable, non-volatile readers).
Qos latest_value_qos();

// RELIABLE + KEEP_ALL + VOLATILE with at most max_samples_in_flight samples held per entity: a
// reader whose history is full stops acknowledging, the writer's history fills, and dds_write
// blocks up to writer_max_blocking before it returns DDS_RETCODE_TIMEOUT (the caller retries:
// nothing is dropped). Readers should join before writers publish (volatile).
Qos back_pressure_stream_qos(std::int32_t max_samples_in_flight = 256,
                             std::chrono::nanoseconds writer_max_blocking = std::chrono::seconds(1));

// VOLATILE + KEEP_LAST depth, RELIABLE (default) or BEST_EFFORT. A reliable keep-last writer
// never blocks on a slow reader for long: old samples are replaced.
enum class Delivery { kReliable, kBestEffort };
Qos events_qos(std::int32_t depth = 16, Delivery delivery = Delivery::kReliable);

}  // namespace l2f::dds
