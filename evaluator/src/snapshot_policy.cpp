// Policy snapshot to BatchPolicy (common/proto/policy.proto).
#include "l2f/evaluator/snapshot_policy.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "l2f/environment.hpp"

namespace l2f::evaluator {

policy::PolicySnapshot read_policy_snapshot(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SnapshotError("cannot open policy snapshot " + path);
  std::stringstream bytes;
  bytes << in.rdbuf();
  policy::PolicySnapshot snapshot;
  if (!snapshot.ParseFromString(bytes.str()))
    throw SnapshotError("policy snapshot " + path + " does not parse (corrupt or truncated)");
  return snapshot;
}

nn::Mlp<float> snapshot_network(const policy::PolicySnapshot& s) {
  if (s.layers_size() == 0) throw SnapshotError("policy snapshot has no layers");
  const int input_size = static_cast<int>(s.layers(0).input_size());
  if (s.has_observation_size() && static_cast<int>(s.observation_size()) != input_size)
    throw SnapshotError("policy snapshot: observation_size = " + std::to_string(s.observation_size()) +
                        " but the first layer takes " + std::to_string(input_size));
  std::vector<nn::LayerSpec> specs;
  int previous = input_size;
  for (int l = 0; l < s.layers_size(); ++l) {
    const auto& layer = s.layers(l);
    const std::string name = "policy snapshot layer " + std::to_string(l);
    if (static_cast<int>(layer.input_size()) != previous || layer.input_size() == 0 || layer.output_size() == 0)
      throw SnapshotError(name + ": input_size " + std::to_string(layer.input_size()) + ", output_size " +
                          std::to_string(layer.output_size()) + " do not chain (previous output " +
                          std::to_string(previous) + ")");
    if (static_cast<std::uint64_t>(layer.weights_size()) !=
            static_cast<std::uint64_t>(layer.input_size()) * layer.output_size() ||
        static_cast<std::uint32_t>(layer.biases_size()) != layer.output_size())
      throw SnapshotError(name + ": " + std::to_string(layer.weights_size()) + " weights and " +
                          std::to_string(layer.biases_size()) + " biases for " + std::to_string(layer.output_size()) +
                          " x " + std::to_string(layer.input_size()));
    nn::Activation activation;
    try {
      activation = nn::activation_from_index(static_cast<int>(layer.activation()));
    } catch (const std::invalid_argument& e) {
      throw SnapshotError(name + ": " + e.what());
    }
    specs.push_back({static_cast<int>(layer.output_size()), activation});
    previous = static_cast<int>(layer.output_size());
  }
  if (previous != layout::kActionSize)
    throw SnapshotError("policy snapshot outputs " + std::to_string(previous) + " values, expected 4 motor actions");
  nn::Mlp<float> network(input_size, specs);
  for (int l = 0; l < s.layers_size(); ++l) {
    const auto& layer = s.layers(l);
    auto W = network.weights(l);
    auto b = network.biases(l);
    for (Eigen::Index r = 0; r < W.rows(); ++r)
      for (Eigen::Index c = 0; c < W.cols(); ++c) W(r, c) = layer.weights(static_cast<int>(r * W.cols() + c));
    for (Eigen::Index r = 0; r < b.size(); ++r) b(r) = layer.biases(static_cast<int>(r));
    if (!W.allFinite() || !b.allFinite())
      throw SnapshotError("policy snapshot layer " + std::to_string(l) + " holds non-finite weights");
  }
  if (s.test_observation_size() > 0) {
    if (s.test_observation_size() != input_size || s.test_action_size() != layout::kActionSize)
      throw SnapshotError("policy snapshot test vector has " + std::to_string(s.test_observation_size()) +
                          " inputs and " + std::to_string(s.test_action_size()) + " outputs");
    Eigen::MatrixXf x(input_size, 1);
    for (int i = 0; i < input_size; ++i) x(i, 0) = s.test_observation(i);
    nn::MlpWorkspace<float> workspace;
    const auto& y = network.forward(x, workspace);
    for (int i = 0; i < layout::kActionSize; ++i)
      if (!(std::abs(y(i, 0) - s.test_action(i)) <= 1e-4f))
        throw SnapshotError("policy snapshot test vector: action " + std::to_string(i) + " computes " +
                            std::to_string(y(i, 0)) + ", stored " + std::to_string(s.test_action(i)));
  }
  return network;
}

BatchPolicy snapshot_policy(const policy::PolicySnapshot& snapshot) {
  return nn::MlpFunction(snapshot_network(snapshot));
}

}  // namespace l2f::evaluator
