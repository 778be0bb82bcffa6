#include "l2f/learner/dds_learner.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>

#include "l2f/idl/policy.hpp"
#include "l2f/idl/run_config.hpp"

namespace l2f::learner {

DdsTransitionSource::DdsTransitionSource(const dds::Participant& participant, std::uint32_t steps_per_batch,
                                         std::uint32_t steps_in_flight)
    : topic_(idl::transitions_topic(participant)),
      reader_(participant, topic_, idl::transitions_qos(steps_per_batch, steps_in_flight)),
      ready_(reader_),
      waitset_(participant),
      writers_(reader_, {.arrivals = false, .writer_guids = true}) {
  waitset_.attach(ready_, 1);
}

std::size_t DdsTransitionSource::take(std::vector<IncomingBatch>& out, std::size_t max_batches) {
  // Reuses the step vectors of earlier batches (no allocation once warm).
  for (auto& batch : out) spare_.push_back(std::move(batch));
  out.clear();
  while (out.size() < max_batches) {
    const std::size_t before = out.size();
    reader_.take_each<l2f_wire_TransitionBatch>([&](const l2f_wire_TransitionBatch& wire,
                                                    const dds_sample_info_t& info) {
      IncomingBatch batch;
      if (!spare_.empty()) {
        batch = std::move(spare_.back());
        spare_.pop_back();
      }
      if (const auto rejection = idl::from_wire(wire, batch.header, batch.steps)) {
        ++rejections_[rejection->reason];
        log_.warn(rejection->reason, "transition sample rejected (" + rejection->reason + "): " + rejection->detail);
        spare_.push_back(std::move(batch));
        return;
      }
      batch.writer = writer_identity(info.publication_handle);
      batch.written_ns = info.source_timestamp > 0 ? static_cast<std::uint64_t>(info.source_timestamp) : 0;
      out.push_back(std::move(batch));
    });
    if (out.size() == before) break;
  }
  return out.size();
}

std::uint64_t DdsTransitionSource::writer_identity(dds_instance_handle_t publication) {
  // A writer's publication handle is that of its proxy on this side, and a writer rediscovered
  // after its participant's lease expired (a cut link) gets a new one: the stream rules must
  // see the same writer, so it is named by its GUID, recorded when it matched (a batch taken
  // after its writer is gone is named too). A writer never seen matched keeps its handle.
  const auto guid = writers_.writer_guid(publication);
  return guid ? identity_of_guid(guid->writer) : publication;
}

std::uint64_t DdsTransitionSource::identity_of_guid(const std::array<unsigned char, 16>& writer_guid) {
  std::uint64_t hash = 14695981039346656037ull;
  for (unsigned char byte : writer_guid) hash = (hash ^ byte) * 1099511628211ull;
  return hash == 0 ? 1 : hash;
}

std::map<std::string, std::uint64_t> DdsTransitionSource::wire_rejections() const {
  auto counts = rejections_;
  dds_sample_lost_status_t lost{};
  if (dds_get_sample_lost_status(reader_.get(), &lost) == DDS_RETCODE_OK && lost.total_count > 0)
    counts["dds_sample_lost"] = lost.total_count;
  return counts;
}

void DdsTransitionSource::wait(std::chrono::milliseconds timeout) { waitset_.wait(timeout); }

bool DdsTransitionSource::drain() {
  std::vector<IncomingBatch> discarded;
  while (take(discarded, 256) > 0) {
  }
  return reader_.matched_writers() == 0;
}

DdsPolicyPublisher::DdsPolicyPublisher(const dds::Participant& participant)
    : deployed_topic_(idl::policy_topic(participant, idl::PolicyStream::kDeployed)),
      behaviour_topic_(idl::policy_topic(participant, idl::PolicyStream::kBehaviour)),
      deployed_writer_(participant, deployed_topic_, idl::policy_qos()),
      behaviour_writer_(participant, behaviour_topic_, idl::policy_qos()),
      sample_(l2f_msg_dds__PolicySnapshot__desc) {}

void DdsPolicyPublisher::publish(const policy::PolicySnapshot* deployed, const policy::PolicySnapshot& behaviour) {
  if (deployed != nullptr) {
    idl::to_wire(*deployed, *sample_);
    deployed_writer_.write(sample_.get());
  }
  idl::to_wire(behaviour, *sample_);
  behaviour_writer_.write(sample_.get());
}

bool DdsPolicyPublisher::flush(std::chrono::nanoseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  if (!deployed_writer_.wait_for_acknowledgments(timeout)) return false;
  const auto left =
      std::max<std::chrono::nanoseconds>(deadline - std::chrono::steady_clock::now(), std::chrono::nanoseconds(0));
  return behaviour_writer_.wait_for_acknowledgments(left);
}

bool DdsPolicyPublisher::wait_for_deployed_readers(std::uint32_t count, std::chrono::nanoseconds timeout) const {
  return deployed_writer_.wait_for_readers(count, timeout);
}

bool drain_until_actors_left(DdsTransitionSource& source, const DdsPolicyPublisher& publisher,
                             std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  bool policy_acknowledged = false, no_writers = false;
  while (!(policy_acknowledged && no_writers) && std::chrono::steady_clock::now() < deadline) {
    no_writers = source.drain();
    if (!policy_acknowledged) policy_acknowledged = publisher.flush(std::chrono::milliseconds(10));
    if (!no_writers) source.wait(std::chrono::milliseconds(10));
  }
  if (!policy_acknowledged) spdlog::warn("the final policy was not acknowledged by every reader");
  return no_writers;
}

RunConfigPublisher::RunConfigPublisher(const dds::Participant& participant, const std::string& run_id,
                                       const config::RunConfig& config)
    : topic_(idl::run_config_topic(participant)), writer_(participant, topic_, idl::run_config_qos()) {
  dds::OwnedSample<l2f_wire_RunConfiguration> sample(l2f_wire_RunConfiguration_desc);
  idl::to_wire(run_id, config, *sample);
  writer_.write(sample.get());
}

}  // namespace l2f::learner
