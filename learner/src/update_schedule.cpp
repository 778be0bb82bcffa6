// The update schedule (learner/include/l2f/learner/update_schedule.hpp).
#include "l2f/learner/update_schedule.hpp"

#include <stdexcept>

namespace l2f::learner {

IntervalSchedule::IntervalSchedule(std::uint64_t warmup_steps, std::uint64_t interval_steps)
    : warmup_(warmup_steps), interval_(interval_steps) {
  if (interval_ == 0) throw std::invalid_argument("IntervalSchedule: interval 0");
}

UpdateSchedule UpdateSchedule::from_config(const config::Td3Config& td3) {
  return UpdateSchedule(IntervalSchedule(td3.critic_warmup_steps(), td3.critic_update_interval_steps()),
                        IntervalSchedule(td3.actor_warmup_steps(), td3.actor_update_interval_steps()));
}

}  // namespace l2f::learner
