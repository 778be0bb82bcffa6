// A policy snapshot file (policy.pb, best_policy.pb): protobuf parse, verification, one run.
#include <Eigen/Core>

#include "l2f/policy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  l2f::policy::PolicySnapshot snapshot;
  if (!snapshot.ParseFromArray(data, static_cast<int>(size))) return 0;
  try {
    l2f::policy::PolicyRunner runner(snapshot);
    Eigen::MatrixXf observations = Eigen::MatrixXf::Zero(snapshot.observation_size(), 1), actions;
    runner(observations, actions);
  } catch (const l2f::policy::SnapshotError&) {
  }
  return 0;
}
