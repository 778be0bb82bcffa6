#include "l2f/actor/dds_adapters.hpp"

#include <optional>

#include <spdlog/spdlog.h>

#include <thread>

namespace l2f::actor {

using namespace std::chrono_literals;

DdsTransitionAdder::DdsTransitionAdder(const dds::Participant& participant, std::uint32_t actor_id,
                                       std::uint32_t steps_per_batch, std::uint32_t steps_in_flight,
                                       const std::atomic<bool>& stop)
    : actor_id_(actor_id),
      steps_per_batch_(std::max<std::uint32_t>(1, steps_per_batch)),
      stop_(stop),
      topic_(idl::transitions_topic(participant)),
      writer_(participant, topic_, idl::transitions_qos(steps_per_batch, steps_in_flight)),
      sample_(l2f_wire_TransitionBatch_desc) {
  header_.actor_id = actor_id;
  header_.actor_incarnation = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  pending_.reserve(steps_per_batch_);
}

void DdsTransitionAdder::set_run(const std::string& run_id, std::uint64_t environment_hash) {
  flush();
  header_.run_id = run_id;
  header_.environment_hash = environment_hash;
}

void DdsTransitionAdder::set_policy_version(std::uint64_t version) {
  if (version == header_.policy_version) return;
  flush();
  header_.policy_version = version;
}

void DdsTransitionAdder::add(const learner::StepRecord& step) {
  pending_.push_back(step);
  pending_.back().actor_id = actor_id_;
  if (pending_.size() >= steps_per_batch_) flush();
}

void DdsTransitionAdder::flush() {
  if (pending_.empty()) return;
  header_.batch_sequence_number = sequence_;
  idl::to_wire(header_, pending_, *sample_);
  const auto started = std::chrono::steady_clock::now();
  // No learner: wait for one (what is written to no reader of a volatile topic is gone).
  while (writer_.matched_readers() == 0 && !stop_) {
    writer_.wait_for_readers(1, 200ms);
    if (on_blocked_) on_blocked_();
  }
  // Back-pressure: the write times out while the learner's resources are full; retry. Once the
  // actor is stopping, for at most kStopWriteTimeout more: the last batch is still worth its
  // steps, but a learner that takes nothing must not keep the process from exiting.
  constexpr auto kStopWriteTimeout = std::chrono::seconds(5);
  std::optional<std::chrono::steady_clock::time_point> stopping_since;
  bool written = false;
  while (!(written = writer_.try_write(sample_.get()))) {
    if (stop_) {
      const auto now = std::chrono::steady_clock::now();
      if (!stopping_since) stopping_since = now;
      if (now - *stopping_since > kStopWriteTimeout) break;
    }
    if (on_blocked_) on_blocked_();
  }
  blocked_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  // A batch not written (or written to no learner) is not counted as sent.
  if (!written || (stop_ && writer_.matched_readers() == 0)) {
    unsent_steps_ += pending_.size();
    pending_.clear();
    return;
  }
  ++sequence_;
  steps_sent_ += pending_.size();
  pending_.clear();
}

bool DdsTransitionAdder::finish(std::chrono::milliseconds timeout) {
  flush();
  return writer_.wait_for_acks(timeout);
}

std::shared_ptr<const VersionedPolicy> make_versioned_policy(const policy::PolicySnapshot& snapshot) {
  return make_versioned_policy(std::make_shared<policy::PolicyRunner>(snapshot));
}

std::shared_ptr<const VersionedPolicy> make_versioned_policy(std::shared_ptr<policy::PolicyRunner> runner) {
  auto versioned = std::make_shared<VersionedPolicy>();
  versioned->version = runner->policy_version();
  versioned->training_step = runner->training_step();
  versioned->act = [runner](const Eigen::MatrixXf& observations, Eigen::MatrixXf& actions) {
    (*runner)(observations, actions);
  };
  return versioned;
}

DdsPolicySource::DdsPolicySource(const dds::Participant& participant, int observation_size,
                                 idl::PolicyStream stream)
    : observation_size_(observation_size),
      topic_(idl::policy_topic(participant, stream)),
      reader_(participant, topic_, idl::policy_qos()),
      run_config_topic_(idl::run_config_topic(participant)),
      run_config_reader_(participant, run_config_topic_, idl::run_config_qos()),
      ready_(reader_),
      waitset_(participant),
      policy_listener_(reader_, {}),
      run_config_listener_(run_config_reader_, {}) {
  waitset_.attach(ready_, 1);
}

void DdsPolicySource::follow_run(const idl::RunConfiguration& run) {
  run_id_ = run.run_id;
  environment_hash_ = run.environment_hash;
  filter_.pin_run(run.run_id);
  if (auto pending = filter_.set_learner(run.publisher_participant)) install(*pending);
}

void DdsPolicySource::reject(const std::string& reason, const std::string& detail) {
  ++rejections_[reason];
  log_.warn(reason, "policy sample rejected (" + reason + "): " + detail);
}

void DdsPolicySource::install(policy::PolicySnapshot snapshot, std::shared_ptr<policy::PolicyRunner> runner) {
  try {
    current_ = runner ? make_versioned_policy(std::move(runner)) : make_versioned_policy(snapshot);
    current_snapshot_ = std::make_shared<const policy::PolicySnapshot>(std::move(snapshot));
    ++accepted_;
    accepted_at_ = std::chrono::steady_clock::now();
  } catch (const policy::SnapshotError& e) {
    reject("verification", e.what());
  }
}

void DdsPolicySource::poll() {
  // Each flag is lowered right before its take, which empties the reader (a sample arriving
  // meanwhile raises it again). The run-configuration flag stays raised until a run is pinned:
  // lowered without a take, it would leave a configuration that came first unread.
  const bool policy_arrived = policy_listener_.lower();
  // A learner of the pinned run that was restarted announces itself with a new configuration.
  if (!run_id_.empty() && run_config_listener_.lower()) {
    run_config_reader_.take_all<l2f_wire_RunConfiguration>([&](const l2f_wire_RunConfiguration& wire,
                                                               const dds_sample_info_t& info) {
      idl::RunConfiguration configuration;
      if (idl::from_wire(wire, configuration) || configuration.run_id != run_id_ ||
          configuration.environment_hash != environment_hash_)
        return;
      configuration.publisher_participant = run_config_listener_.writer_participant(info.publication_handle);
      if (!configuration.publisher_participant.empty() && configuration.publisher_participant != filter_.learner()) {
        spdlog::info("run {}: the learner is now participant {}", run_id_, configuration.publisher_participant);
        if (auto pending = filter_.set_learner(configuration.publisher_participant)) install(*pending);
      }
    });
  }
  if (!policy_arrived) return;
  reader_.take_all<l2f_msg_dds__PolicySnapshot_>([&](const l2f_msg_dds__PolicySnapshot_& wire,
                                                    const dds_sample_info_t& info) {
    policy::PolicySnapshot snapshot;
    if (const auto rejection = idl::from_wire(wire, snapshot)) return reject(rejection->reason, rejection->detail);
    if (static_cast<int>(snapshot.observation_size()) != observation_size_)
      return reject("observation_size", std::to_string(snapshot.observation_size()) + " values, expected " +
                                            std::to_string(observation_size_));
    // Verified once: the runner that checked the snapshot is the one that flies it.
    std::shared_ptr<policy::PolicyRunner> runner;
    try {
      runner = std::make_shared<policy::PolicyRunner>(snapshot);
    } catch (const policy::SnapshotError& e) {
      return reject("verification", e.what());
    }
    if (const auto rejection = filter_.admit(snapshot, policy_listener_.writer_participant(info.publication_handle)))
      return reject(rejection->reason, rejection->detail);
    install(std::move(snapshot), std::move(runner));
  });
}

std::uint64_t DdsPolicySource::rejected() const {
  std::uint64_t total = 0;
  for (const auto& [reason, count] : rejections_) total += count;
  return total;
}

std::shared_ptr<const VersionedPolicy> DdsPolicySource::latest() {
  poll();
  return current_;
}

std::shared_ptr<const VersionedPolicy> DdsPolicySource::wait_for_policy(const std::atomic<bool>& stop,
                                                                        const std::function<void()>& tick) {
  while (!stop) {
    poll();
    if (current_) return current_;
    waitset_.wait(200ms);
    if (tick) tick();
  }
  return nullptr;
}

LearnerWatch::LearnerWatch(const dds::Participant& participant)
    : topic_(idl::status_topic(participant)), reader_(participant, topic_, idl::status_qos()) {}

bool LearnerWatch::learner_finished() {
  if (finished_) return true;
  reader_.take_each<l2f_wire_Status>([&](const l2f_wire_Status& wire, const dds_sample_info_t&) {
    idl::Status status;
    if (idl::from_wire(wire, status)) return;  // malformed heartbeats are the monitor's to count
    if (status.role == "learner" && status.state == "finished") finished_ = true;
  });
  return finished_;
}

std::optional<idl::RunConfiguration> wait_for_run_configuration(const dds::Participant& participant,
                                                                const std::atomic<bool>& stop,
                                                                const std::function<void()>& tick) {
  const auto topic = idl::run_config_topic(participant);
  const dds::Reader reader(participant, topic, idl::run_config_qos());
  // The learner is named also when it left before the take (a late evaluator).
  dds::ReaderListener writers(reader, {.arrivals = false, .writer_guids = true});
  const dds::ReadCondition ready(reader);
  const dds::WaitSet waitset(participant);
  waitset.attach(ready, 1);
  std::optional<idl::RunConfiguration> result;
  while (!stop && !result) {
    reader.take_each<l2f_wire_RunConfiguration>([&](const l2f_wire_RunConfiguration& wire,
                                                   const dds_sample_info_t& info) {
      idl::RunConfiguration configuration;
      if (const auto rejection = idl::from_wire(wire, configuration)) {
        spdlog::warn("run configuration rejected ({}): {}", rejection->reason, rejection->detail);
        return;
      }
      configuration.publisher_participant = writers.writer_participant(info.publication_handle);
      result = std::move(configuration);
    });
    if (!result) waitset.wait(200ms);
    if (tick) tick();
  }
  return result;
}

}  // namespace l2f::actor
