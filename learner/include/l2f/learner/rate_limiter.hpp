// Keeps the paper's update-to-data ratio whatever the number or speed of actors.
//
// The update schedule (update_schedule.hpp, the same one l2f-train runs) is a ratio of updates
// per inserted transition. With many actors the learner keeps it like Reverb's SampleToInsertRatio limiter:
// it waits when it is ahead (no update is due for the data it has), and it stops taking
// transitions (so the reliable KEEP_ALL transitions topic pushes back on the actors) when the
// inserted steps run more than `max_error_steps` ahead of what the updates done so far cover.
#pragma once

#include <algorithm>
#include <cstdint>

#include "l2f/learner/update_schedule.hpp"

namespace l2f::learner {

class SampleToInsertLimiter {
 public:
  SampleToInsertLimiter(IntervalSchedule schedule, std::uint64_t max_error_steps)
      : schedule_(schedule), max_error_steps_(std::max<std::uint64_t>(1, max_error_steps)) {}

  // An update may run: it is due for the data inserted so far.
  bool can_update(std::uint64_t inserted, std::uint64_t updates_done) const {
    return updates_done < schedule_.due(inserted);
  }
  // More data may be inserted: the inserted steps are less than max_error_steps ahead of the
  // steps the updates done so far cover. Before the warm-up ends nothing is due, so inserting
  // is always allowed there.
  bool can_insert(std::uint64_t inserted, std::uint64_t updates_done) const {
    return insert_headroom(inserted, updates_done) > 0;
  }
  // How many more steps may be inserted before the bound is reached (0: none).
  std::uint64_t insert_headroom(std::uint64_t inserted, std::uint64_t updates_done) const {
    const std::uint64_t covered = std::max(schedule_.steps_covering(updates_done), schedule_.warmup_steps());
    const std::uint64_t bound = covered + max_error_steps_;
    return inserted < bound ? bound - inserted : 0;
  }
  // Due updates not yet done (what the learner owes the data).
  std::uint64_t backlog(std::uint64_t inserted, std::uint64_t updates_done) const {
    const std::uint64_t due = schedule_.due(inserted);
    return due > updates_done ? due - updates_done : 0;
  }
  const IntervalSchedule& schedule() const { return schedule_; }
  std::uint64_t max_error_steps() const { return max_error_steps_; }

 private:
  IntervalSchedule schedule_;
  std::uint64_t max_error_steps_;
};

}  // namespace l2f::learner
