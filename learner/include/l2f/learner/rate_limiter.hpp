// Keeps the paper's update-to-data ratio whatever the number or speed of actors.
//
// The single-process schedule (FACTS section 4: one critic update every 10 environment steps
// from step 15,000, one actor update every 20 from 30,000) is a ratio of updates per inserted
// transition. With many actors the learner keeps it like Reverb's SampleToInsertRatio limiter:
// it waits when it is ahead (no update is due for the data it has), and it stops taking
// transitions (so the reliable KEEP_ALL transitions topic pushes back on the actors) when the
// inserted steps run more than `max_error_steps` ahead of what the updates done so far cover.
#pragma once

#include <algorithm>
#include <cstdint>

namespace l2f::learner {

// "One update every `interval_steps` environment steps, from step `warmup_steps` on": update k
// falls due at the k-th step t >= warmup with t % interval == 0 (0-based step index).
struct IntervalSchedule {
  std::uint64_t warmup_steps = 0;
  std::uint64_t interval_steps = 1;

  // Updates due once `inserted` steps (indices 0 .. inserted - 1) are in the buffer.
  std::uint64_t due(std::uint64_t inserted) const {
    if (inserted <= warmup_steps) return 0;
    return multiples_below(inserted) - multiples_below(warmup_steps);
  }
  // Whether the step with 0-based index `step` triggers an update (the single-process loop).
  bool triggers(std::uint64_t step) const { return step >= warmup_steps && step % interval_steps == 0; }
  // The fewest inserted steps for which `updates` updates are due.
  std::uint64_t steps_covering(std::uint64_t updates) const {
    if (updates == 0) return 0;
    const std::uint64_t first = multiples_below(warmup_steps);  // index of the first due multiple
    return (first + updates - 1) * interval_steps + 1;
  }

 private:
  // Number of t in [0, n) with t % interval == 0.
  std::uint64_t multiples_below(std::uint64_t n) const { return (n + interval_steps - 1) / interval_steps; }
};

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
    const std::uint64_t covered = std::max(schedule_.steps_covering(updates_done), schedule_.warmup_steps);
    return inserted < covered + max_error_steps_;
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
