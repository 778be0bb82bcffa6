#include "l2f/dds/entity.hpp"

#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "l2f/dds/config.hpp"

namespace l2f::dds {
namespace {

dds_entity_t create_participant(dds_domainid_t domain_id) {
  // The configuration must be in the environment before Cyclone creates the domain.
  ensure_cyclonedds_uri();
  return check(dds_create_participant(domain_id, nullptr, nullptr), "dds_create_participant");
}

// Waits on a fresh waitset for `status` of `entity` until satisfied() or the deadline.
template <typename Satisfied>
bool wait_for_status(dds_entity_t entity, std::uint32_t status, std::chrono::nanoseconds timeout,
                     Satisfied&& satisfied) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  check(dds_set_status_mask(entity, status), "dds_set_status_mask");
  Entity waitset(check(dds_create_waitset(check(dds_get_participant(entity), "dds_get_participant")),
                       "dds_create_waitset"));
  check(dds_waitset_attach(waitset.get(), entity, entity), "dds_waitset_attach");
  while (!satisfied()) {
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds::zero()) return false;
    check(dds_waitset_wait(waitset.get(), nullptr, 0, to_dds_duration(left)), "dds_waitset_wait");
  }
  return true;
}

}  // namespace

dds_duration_t to_dds_duration(std::chrono::nanoseconds duration) noexcept {
  if (duration.count() < 0 || duration == std::chrono::nanoseconds::max()) return DDS_INFINITY;
  return static_cast<dds_duration_t>(duration.count());
}

Entity::~Entity() { reset(); }
Entity::Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}
Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    reset();
    handle_ = std::exchange(other.handle_, 0);
  }
  return *this;
}
void Entity::reset() noexcept {
  // A child already deleted with its parent answers "already deleted": nothing to do then.
  if (handle_ > 0) dds_delete(handle_);
  handle_ = 0;
}

Participant::Participant(dds_domainid_t domain_id) : Entity(create_participant(domain_id)) {}

Topic::Topic(const Participant& participant, const dds_topic_descriptor_t& descriptor, const std::string& name,
             const Qos& qos)
    : Entity(check(dds_create_topic(participant.get(), &descriptor, name.c_str(), qos.get(), nullptr),
                   "dds_create_topic")) {}

Writer::Writer(const Participant& participant, const Topic& topic, const Qos& qos)
    : Entity(check(dds_create_writer(participant.get(), topic.get(), qos.get(), nullptr), "dds_create_writer")) {}

bool Writer::wait_for_acks(std::chrono::milliseconds timeout) const {
  return dds_wait_for_acks(get(), DDS_MSECS(timeout.count())) == DDS_RETCODE_OK;
}

void Writer::write(const void* sample) const { check(dds_write(get(), sample), "dds_write"); }

void Writer::write(const void* sample, dds_time_t source_timestamp) const {
  check(dds_write_ts(get(), sample, source_timestamp), "dds_write_ts");
}

bool Writer::try_write(const void* sample) const {
  const dds_return_t rc = dds_write(get(), sample);
  if (rc == DDS_RETCODE_TIMEOUT) return false;
  check(rc, "dds_write");
  return true;
}

std::uint32_t Writer::matched_readers() const {
  dds_publication_matched_status_t status;
  check(dds_get_publication_matched_status(get(), &status), "dds_get_publication_matched_status");
  return status.current_count;
}

bool Writer::wait_for_readers(std::uint32_t count, std::chrono::nanoseconds timeout) const {
  return wait_for_status(get(), DDS_PUBLICATION_MATCHED_STATUS, timeout,
                         [&] { return matched_readers() >= count; });
}

bool Writer::wait_for_acknowledgments(std::chrono::nanoseconds timeout) const {
  const dds_return_t rc = dds_wait_for_acks(get(), to_dds_duration(timeout));
  if (rc == DDS_RETCODE_TIMEOUT) return false;
  check(rc, "dds_wait_for_acks");
  return true;
}

Reader::Reader(const Participant& participant, const Topic& topic, const Qos& qos)
    : Entity(check(dds_create_reader(participant.get(), topic.get(), qos.get(), nullptr), "dds_create_reader")) {}

std::uint32_t Reader::matched_writers() const {
  dds_subscription_matched_status_t status;
  check(dds_get_subscription_matched_status(get(), &status), "dds_get_subscription_matched_status");
  return status.current_count;
}

bool Reader::wait_for_writers(std::uint32_t count, std::chrono::nanoseconds timeout) const {
  return wait_for_status(get(), DDS_SUBSCRIPTION_MATCHED_STATUS, timeout,
                         [&] { return matched_writers() >= count; });
}

std::optional<Reader::WriterGuid> Reader::writer_guid(dds_instance_handle_t publication) const {
  dds_builtintopic_endpoint_t* endpoint = dds_get_matched_publication_data(get(), publication);
  if (endpoint == nullptr) return std::nullopt;
  WriterGuid guid;
  std::copy(std::begin(endpoint->key.v), std::end(endpoint->key.v), guid.writer.begin());
  std::copy(std::begin(endpoint->participant_key.v), std::end(endpoint->participant_key.v), guid.participant.begin());
  dds_builtintopic_free_endpoint(endpoint);
  return guid;
}

std::string Reader::writer_participant(dds_instance_handle_t publication) const {
  const auto guid = writer_guid(publication);
  return guid ? guid->participant_hex() : std::string();
}

std::string Reader::WriterGuid::participant_hex() const {
  static const char* kHex = "0123456789abcdef";
  std::string hex;
  for (unsigned char byte : participant) {
    hex += kHex[byte >> 4];
    hex += kHex[byte & 15];
  }
  return hex;
}

void Reader::return_loan(void** samples, std::int32_t count) const noexcept {
  if (count > 0) dds_return_loan(get(), samples, count);
}

ReadCondition::ReadCondition(const Reader& reader, std::uint32_t mask)
    : Entity(check(dds_create_readcondition(reader.get(), mask), "dds_create_readcondition")) {}

ReaderListener::ReaderListener(const Reader& reader, Uses uses)
    : reader_(reader), uses_{uses.arrivals, uses.writer_guids, std::max<std::size_t>(uses.remembered_writers, 1)} {
  dds_listener_t* listener = dds_create_listener(this);
  if (listener == nullptr) throw DdsError("dds_create_listener", DDS_RETCODE_OUT_OF_RESOURCES);
  if (uses_.arrivals) dds_lset_data_available(listener, &ReaderListener::on_data_available);
  if (uses_.writer_guids) dds_lset_subscription_matched(listener, &ReaderListener::on_subscription_matched);
  const dds_return_t set = dds_set_listener(reader_.get(), listener);
  dds_delete_listener(listener);
  check(set, "dds_set_listener");
  // Writers matched before the listener was set.
  if (uses_.writer_guids) record_matched();
}

ReaderListener::~ReaderListener() { dds_set_listener(reader_.get(), nullptr); }

void ReaderListener::on_data_available(dds_entity_t, void* self) {
  static_cast<ReaderListener*>(self)->raised_.store(true, std::memory_order_release);
}

void ReaderListener::on_subscription_matched(dds_entity_t, dds_subscription_matched_status_t status, void* self) {
  if (status.current_count_change > 0) static_cast<ReaderListener*>(self)->record_matched();
}

// DDS is asked outside mutex_ (here and in writer_guid()): this runs on Cyclone's thread, and no
// lock of ours is ever held across a call into Cyclone.
void ReaderListener::record_matched() {
  std::vector<dds_instance_handle_t> handles(64);
  for (;;) {
    const dds_return_t n = dds_get_matched_publications(reader_.get(), handles.data(), handles.size());
    if (n < 0) return;  // the reader is being deleted
    const bool complete = static_cast<std::size_t>(n) <= handles.size();
    handles.resize(static_cast<std::size_t>(n));
    if (complete) break;
  }
  std::vector<std::pair<dds_instance_handle_t, Reader::WriterGuid>> found;
  for (const auto publication : handles)
    // Unmatched again in between: nothing to record (its samples, if any, keep their handle).
    if (const auto guid = reader_.writer_guid(publication)) found.emplace_back(publication, *guid);
  const std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [publication, guid] : found) remember_locked(publication, guid);
}

void ReaderListener::remember_locked(dds_instance_handle_t publication, const Reader::WriterGuid& guid) {
  if (!guids_.emplace(publication, guid).second) return;
  order_.push_back(publication);
  while (order_.size() > uses_.remembered_writers) {
    guids_.erase(order_.front());
    order_.pop_front();
  }
}

std::optional<Reader::WriterGuid> ReaderListener::writer_guid(dds_instance_handle_t publication) {
  if (!uses_.writer_guids) return reader_.writer_guid(publication);
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (const auto known = guids_.find(publication); known != guids_.end()) return known->second;
  }
  // Matched, and its listener call still to come.
  const auto guid = reader_.writer_guid(publication);
  if (guid) {
    const std::lock_guard<std::mutex> lock(mutex_);
    remember_locked(publication, *guid);
  }
  return guid;
}

std::string ReaderListener::writer_participant(dds_instance_handle_t publication) {
  const auto guid = writer_guid(publication);
  return guid ? guid->participant_hex() : std::string();
}

GuardCondition::GuardCondition(const Participant& participant)
    : Entity(check(dds_create_guardcondition(participant.get()), "dds_create_guardcondition")) {}

void GuardCondition::trigger() const { check(dds_set_guardcondition(get(), true), "dds_set_guardcondition"); }
void GuardCondition::clear() const { check(dds_set_guardcondition(get(), false), "dds_set_guardcondition"); }
bool GuardCondition::triggered() const {
  bool value = false;
  check(dds_read_guardcondition(get(), &value), "dds_read_guardcondition");
  return value;
}

WaitSet::WaitSet(const Participant& participant)
    : Entity(check(dds_create_waitset(participant.get()), "dds_create_waitset")) {}

void WaitSet::attach(const Entity& condition, dds_attach_t token) const {
  check(dds_waitset_attach(get(), condition.get(), token), "dds_waitset_attach");
}

void WaitSet::detach(const Entity& condition) const {
  check(dds_waitset_detach(get(), condition.get()), "dds_waitset_detach");
}

std::size_t WaitSet::wait(std::chrono::nanoseconds timeout, std::span<dds_attach_t> triggered) const {
  return static_cast<std::size_t>(
      check(dds_waitset_wait(get(), triggered.data(), triggered.size(), to_dds_duration(timeout)), "dds_waitset_wait"));
}

std::size_t WaitSet::wait(std::chrono::nanoseconds timeout) const {
  return static_cast<std::size_t>(check(dds_waitset_wait(get(), nullptr, 0, to_dds_duration(timeout)), "dds_waitset_wait"));
}

}  // namespace l2f::dds
