// A listener for multi-process tests: everything the processes of one DDS domain publish on the
// status, metrics and policy topics, collected by a thread of its own.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "l2f/dds/entity.hpp"
#include "l2f/idl/metrics.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/status.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/policy.hpp"

namespace l2f::test {

class DdsListener {
 public:
  explicit DdsListener(dds_domainid_t domain)
      : participant_(domain),
        status_topic_(idl::status_topic(participant_)),
        metrics_topic_(idl::metrics_topic(participant_)),
        policy_topic_(idl::policy_topic(participant_)),
        status_reader_(participant_, status_topic_, idl::status_qos()),
        metrics_reader_(participant_, metrics_topic_, idl::metrics_qos()),
        policy_reader_(participant_, policy_topic_, idl::policy_qos()),
        thread_([this] { loop(); }) {}
  ~DdsListener() {
    stop_ = true;
    thread_.join();
  }

  std::map<std::string, double> metrics(const std::string& role, const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    return metrics_[role + "/" + id];
  }
  double metric(const std::string& role, const std::string& id, const std::string& name, double missing = -1) {
    const auto m = metrics(role, id);
    const auto it = m.find(name);
    return it == m.end() ? missing : it->second;
  }
  std::uint64_t status_policy_version(const std::string& role, const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    return status_version_[role + "/" + id];
  }
  // The state of the newest heartbeat of role/id ("" when none was received).
  std::string status_state(const std::string& role, const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = status_state_.find(role + "/" + id);
    return it == status_state_.end() ? std::string() : it->second;
  }
  std::vector<std::uint64_t> policy_versions() {
    std::lock_guard<std::mutex> lock(mutex_);
    return policy_versions_;
  }
  // The newest valid policy snapshot received (empty before the first).
  std::optional<policy::PolicySnapshot> last_policy() {
    std::lock_guard<std::mutex> lock(mutex_);
    return last_policy_;
  }
  bool wait_for(const std::function<bool()>& condition, std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!condition()) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return true;
  }

 private:
  void loop() {
    while (!stop_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(mutex_);
      status_reader_.take_each<l2f_wire_Status>([&](const l2f_wire_Status& wire, const dds_sample_info_t&) {
        idl::Status s;
        if (idl::from_wire(wire, s)) return;
        status_version_[s.role + "/" + s.id] = s.policy_version;
        status_state_[s.role + "/" + s.id] = s.state;
      });
      metrics_reader_.take_each<l2f_wire_Metrics>([&](const l2f_wire_Metrics& wire, const dds_sample_info_t&) {
        idl::Metrics m;
        if (idl::from_wire(wire, m)) return;
        for (const auto& [name, value] : m.values) metrics_[m.source_role + "/" + m.source_id][name] = value;
      });
      policy_reader_.take_each<l2f_msg_dds__PolicySnapshot_>(
          [&](const l2f_msg_dds__PolicySnapshot_& wire, const dds_sample_info_t&) {
            policy::PolicySnapshot snapshot;
            if (idl::from_wire(wire, snapshot)) return;
            policy_versions_.push_back(snapshot.policy_version());
            last_policy_ = std::move(snapshot);
          });
    }
  }

  dds::Participant participant_;
  dds::Topic status_topic_, metrics_topic_, policy_topic_;
  dds::Reader status_reader_, metrics_reader_, policy_reader_;
  std::mutex mutex_;
  std::map<std::string, std::map<std::string, double>> metrics_;
  std::map<std::string, std::uint64_t> status_version_;
  std::map<std::string, std::string> status_state_;
  std::vector<std::uint64_t> policy_versions_;
  std::optional<policy::PolicySnapshot> last_policy_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace l2f::test
