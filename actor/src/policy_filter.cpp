#include "l2f/actor/policy_filter.hpp"

namespace l2f::actor {

RejectionOr PolicyFilter::check_rising(const Last& last, const policy::PolicySnapshot& snapshot) const {
  if (!last.any) return std::nullopt;
  if (snapshot.policy_version() <= last.version)
    return Rejection{"stale_version", "version " + std::to_string(snapshot.policy_version()) +
                                               " not above version " + std::to_string(last.version)};
  if (snapshot.training_step() < last.training_step)
    return Rejection{"training_step_backwards", "version " + std::to_string(snapshot.policy_version()) +
                                                         " at training step " +
                                                         std::to_string(snapshot.training_step()) + ", below step " +
                                                         std::to_string(last.training_step)};
  return std::nullopt;
}

RejectionOr PolicyFilter::admit(const policy::PolicySnapshot& snapshot, const std::string& participant) {
  if (!run_id_.empty() && snapshot.run_id() != run_id_)
    return Rejection{"foreign_run", "run id '" + snapshot.run_id() + "', expected '" + run_id_ + "'"};
  const bool by_learner = !learner_.empty() && participant == learner_;
  if (!learner_.empty() && !by_learner) {
    if (!participant.empty() && (!pending_ || snapshot.policy_version() > pending_->policy_version())) {
      pending_ = snapshot;
      pending_participant_ = participant;
    }
    return Rejection{"not_from_learner", "version " + std::to_string(snapshot.policy_version()) +
                                                  " from participant " + (participant.empty() ? "?" : participant) +
                                                  ", the run's learner is " + learner_};
  }
  Last& last = by_learner ? last_[participant] : global_;
  if (auto r = check_rising(last, snapshot)) return r;
  last = Last{snapshot.policy_version(), snapshot.training_step(), true};
  if (!by_learner) global_ = last;
  current_version_ = snapshot.policy_version();
  return std::nullopt;
}

std::optional<policy::PolicySnapshot> PolicyFilter::set_learner(const std::string& participant) {
  if (participant.empty() || participant == learner_) return std::nullopt;
  learner_ = participant;
  // Only the current learner's history matters from now on.
  for (auto it = last_.begin(); it != last_.end();) it = it->first == learner_ ? std::next(it) : last_.erase(it);
  std::optional<policy::PolicySnapshot> pending;
  if (pending_ && pending_participant_ == participant) pending = std::move(pending_);
  pending_.reset();
  pending_participant_.clear();
  if (pending && admit(*pending, participant)) pending.reset();
  return pending;
}

void PolicyFilter::reset() {
  last_.clear();
  global_ = Last{};
  current_version_ = 0;
  pending_.reset();
  pending_participant_.clear();
}

}  // namespace l2f::actor
