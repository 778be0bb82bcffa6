#include "l2f/dds/qos.hpp"

#include <utility>

#include "l2f/dds/entity.hpp"

namespace l2f::dds {

Qos::Qos() : qos_(dds_create_qos()) {}
Qos::~Qos() {
  if (qos_ != nullptr) dds_delete_qos(qos_);
}
Qos::Qos(const Qos& other) : qos_(dds_create_qos()) { dds_copy_qos(qos_, other.qos_); }
Qos& Qos::operator=(const Qos& other) {
  if (this != &other) dds_copy_qos(qos_, other.qos_);
  return *this;
}
Qos::Qos(Qos&& other) noexcept : qos_(std::exchange(other.qos_, dds_create_qos())) {}
Qos& Qos::operator=(Qos&& other) noexcept {
  std::swap(qos_, other.qos_);
  return *this;
}

Qos& Qos::reliable(std::chrono::nanoseconds max_blocking) {
  dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, to_dds_duration(max_blocking));
  return *this;
}
Qos& Qos::best_effort() {
  dds_qset_reliability(qos_, DDS_RELIABILITY_BEST_EFFORT, 0);
  return *this;
}
Qos& Qos::keep_last(std::int32_t depth) {
  dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, depth);
  return *this;
}
Qos& Qos::keep_all() {
  dds_qset_history(qos_, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
  return *this;
}
Qos& Qos::volatile_durability() {
  dds_qset_durability(qos_, DDS_DURABILITY_VOLATILE);
  return *this;
}
Qos& Qos::transient_local() {
  dds_qset_durability(qos_, DDS_DURABILITY_TRANSIENT_LOCAL);
  return *this;
}
Qos& Qos::resource_limits(std::int32_t max_samples, std::int32_t max_instances, std::int32_t max_samples_per_instance) {
  dds_qset_resource_limits(qos_, max_samples, max_instances, max_samples_per_instance);
  return *this;
}
Qos& Qos::liveliness_automatic(std::chrono::nanoseconds lease_duration) {
  dds_qset_liveliness(qos_, DDS_LIVELINESS_AUTOMATIC, to_dds_duration(lease_duration));
  return *this;
}

Qos& Qos::xcdr1_data_representation() {
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos_, 1, xcdr1);
  return *this;
}

Qos latest_value_qos() {
  Qos qos;
  qos.reliable().transient_local().keep_last(1);
  return qos;
}

Qos back_pressure_stream_qos(std::int32_t max_samples_in_flight, std::chrono::nanoseconds writer_max_blocking) {
  Qos qos;
  qos.reliable(writer_max_blocking)
      .keep_all()
      .volatile_durability()
      .resource_limits(max_samples_in_flight, DDS_LENGTH_UNLIMITED, max_samples_in_flight);
  return qos;
}

Qos events_qos(std::int32_t depth, Delivery delivery) {
  Qos qos;
  if (delivery == Delivery::kReliable)
    qos.reliable();
  else
    qos.best_effort();
  qos.volatile_durability().keep_last(depth);
  return qos;
}

}  // namespace l2f::dds
