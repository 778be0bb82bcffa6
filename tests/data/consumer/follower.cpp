// Links the installed policy follower: an empty policy is refused by its gates (the reason is
// printed), and nothing flies.
#include <cstdio>

#include "l2f/follower/follower.hpp"

int main() {
  l2f::follower::Follower follower;
  const auto rejection = follower.offer(l2f::follower::PolicyDescription{});
  l2f::follower::MotorCommands commands{};
  const bool flew = follower.act(l2f::follower::StateEstimate{}, l2f::follower::Reference{}, commands);
  std::printf("follower rejected %s flying %d\n", rejection ? rejection->reason.c_str() : "nothing",
              static_cast<int>(flew));
  return rejection && !flew ? 0 : 1;
}
