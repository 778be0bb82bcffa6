// Links only l2f::follower_core: this program exists to fail the build if the core ever needs a
// Protobuf or DDS symbol. It gates and flies a small synthetic policy and exits 1 on any surprise.
#include <cmath>
#include <cstdio>

#include "l2f/follower/follower.hpp"

int main() {
  using namespace l2f::follower;
  PolicyDescription p;
  p.run_id = "standalone";
  p.policy_version = 1;
  p.observation_layout = kObservationLayout;
  p.observation_size = kObservationSize;
  const std::uint32_t sizes[3] = {kObservationSize, 8, kActionSize};
  for (int l = 0; l < 2; ++l) {
    Layer layer;
    layer.input_size = sizes[l];
    layer.output_size = sizes[l + 1];
    for (std::size_t i = 0; i < std::size_t{layer.input_size} * layer.output_size; ++i)
      layer.weights.push_back(0.01f * std::sin(float(i)));
    layer.biases.assign(layer.output_size, 0.05f);
    p.layers.push_back(layer);
  }
  p.test_observation.assign(kObservationSize, 0.1f);
  CompiledPolicy compiled(p);
  p.test_action.resize(kActionSize);
  CompiledPolicy::Workspace workspace;
  compiled.forward(p.test_observation.data(), p.test_action.data(), workspace);
  p.checksum_crc32 = compute_checksum(p);
  Follower follower;
  if (const auto rejection = follower.offer(p)) {
    std::fprintf(stderr, "rejected (%s): %s\n", rejection->reason.c_str(), rejection->detail.c_str());
    return 1;
  }
  MotorCommands out;
  if (!follower.act(StateEstimate{}, Reference{}, out)) {
    std::fprintf(stderr, "act returned false with a policy flying\n");
    return 1;
  }
  for (float a : out.action)
    if (!(a >= -1.f && a <= 1.f)) {
      std::fprintf(stderr, "action %f outside [-1, 1]\n", a);
      return 1;
    }
  std::printf("follower core alone: version %llu flies, pwm %u %u %u %u\n",
              static_cast<unsigned long long>(follower.flying_version()), out.pwm[0], out.pwm[1], out.pwm[2], out.pwm[3]);
  return 0;
}
