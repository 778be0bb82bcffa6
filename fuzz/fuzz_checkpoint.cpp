// A checkpoint file (checkpoint.pb, checkpoints/*.pb): framing, CRCs, header, finite state,
// the replay buffer's stream, and restoring TD3 from a header that reads.
#include <unistd.h>

#include <cstdio>
#include <string>

#include "l2f/config.hpp"
#include "l2f/learner/checkpoint.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/dev/shm/l2f-fuzz-checkpoint-" + std::to_string(::getpid()) + ".pb";
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  std::unique_ptr<l2f::learner::ReplayBuffer> replay;
  try {
    const auto header =
        l2f::learner::read_checkpoint(path, [&](const l2f::checkpoint::CheckpointHeader& h) -> l2f::learner::ReplayBuffer* {
          const auto capacity = h.config().td3().replay_capacity();
          const auto history = h.config().environment().action_history_length();
          // A buffer only of a size a fuzz run can hold; larger stored ones are skipped.
          if (capacity == 0 || capacity > 4096 || history == 0 || history > 64) return nullptr;
          replay = std::make_unique<l2f::learner::ReplayBuffer>(capacity, static_cast<int>(history));
          return replay.get();
        });
    auto config = header.config();
    l2f::config::validate(config);
    if (config.td3().actor().hidden_width() > 64 || config.td3().critic().hidden_width() > 64 ||
        config.td3().actor().hidden_layers() > 3 || config.td3().critic().hidden_layers() > 3 ||
        config.td3().update_shares() > 64)
      return 0;
    const auto parameters = l2f::environment_parameters<float>(config.environment());
    // One thread: the stored share RNGs must match the config's td3.update_shares.
    l2f::learner::Td3 td3(config.td3(), parameters.actor_observation_size(), l2f::layout::kCriticObservationSize, 0, 1);
    l2f::learner::restore_td3(header.td3(), td3);
  } catch (const l2f::learner::CheckpointError&) {
  } catch (const l2f::ConfigError&) {
  }
  return 0;
}
