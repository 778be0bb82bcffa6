#include "l2f/idl/transitions.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include "l2f/config.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/environment.hpp"
#include "wire_checks.hpp"

namespace l2f::idl {
namespace {

using detail::first_non_finite;
using detail::reject;

template <std::size_t N>
void copy_array(const std::array<float, N>& from, float (&to)[N]) {
  std::copy(from.begin(), from.end(), to);
}

template <std::size_t N>
void copy_array(const float (&from)[N], std::array<float, N>& to) {
  std::copy(std::begin(from), std::end(from), to.begin());
}

// Rejection for the first non-finite value of a float array field of step `index`.
template <std::size_t N>
RejectionOr check_finite(const float (&values)[N], std::size_t index, const char* field) {
  const std::size_t bad = first_non_finite(values, N);
  if (bad == N) return std::nullopt;
  return reject("non_finite", "steps[" + std::to_string(index) + "]." + field + "[" + std::to_string(bad) +
                                  "] = " + std::to_string(values[bad]));
}

RejectionOr check_step(const l2f_wire_TransitionStep& step, std::size_t index, std::uint32_t actor_id) {
  const std::string where = "steps[" + std::to_string(index) + "]";
  if (step.actor_id != actor_id)
    return reject("actor_id_mismatch", where + ".actor_id = " + std::to_string(step.actor_id) + ", batch actor_id = " +
                                           std::to_string(actor_id));
  if (auto r = check_finite(step.actor_state, index, "actor_state")) return r;
  if (auto r = check_finite(step.critic_observation, index, "critic_observation")) return r;
  if (auto r = check_finite(step.action, index, "action")) return r;
  if (!std::isfinite(step.reward)) return reject("non_finite", where + ".reward = " + std::to_string(step.reward));
  if (!std::isfinite(step.initial_history_action))
    return reject("non_finite", where + ".initial_history_action = " + std::to_string(step.initial_history_action));
  if (detail::malformed(step.final_observation))
    return reject("malformed_sequence", where + ".final_observation has a length but no buffer");
  const bool final_step = step.terminated || step.truncated;
  const std::uint32_t expected = final_step ? 1 : 0;
  if (step.final_observation._length != expected)
    return reject("final_observation_size", where + ".final_observation has " +
                                                std::to_string(step.final_observation._length) + " entries, expected " +
                                                std::to_string(expected) + (final_step ? " (final step)" : " (not final)"));
  if (final_step) {
    const auto& final_observation = step.final_observation._buffer[0];
    if (auto r = check_finite(final_observation.next_actor_state, index, "final_observation.next_actor_state")) return r;
    if (auto r = check_finite(final_observation.next_critic_observation, index,
                              "final_observation.next_critic_observation"))
      return r;
  }
  return std::nullopt;
}

}  // namespace

void to_wire(const TransitionBatchHeader& header, std::span<const learner::StepRecord> steps,
             l2f_wire_TransitionBatch& wire) {
  if (steps.size() > kMaxStepsPerBatch)
    throw std::invalid_argument("transition batch of " + std::to_string(steps.size()) + " steps, at most " +
                                std::to_string(kMaxStepsPerBatch));
  dds::assign_string(wire.run_id, header.run_id);
  wire.actor_id = header.actor_id;
  wire.batch_sequence_number = header.batch_sequence_number;
  wire.policy_version = header.policy_version;
  wire.environment_hash = header.environment_hash;
  wire.actor_incarnation = header.actor_incarnation;
  auto* out = dds::resize_sequence(wire.steps, static_cast<std::uint32_t>(steps.size()));
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const auto& step = steps[i];
    auto& w = out[i];
    w.actor_id = step.actor_id;
    w.env_id = step.env_id;
    w.episode_id = step.episode_id;
    w.step_in_episode = step.step_in_episode;
    copy_array(step.actor_state, w.actor_state);
    copy_array(step.critic_observation, w.critic_observation);
    copy_array(step.action, w.action);
    w.reward = step.reward;
    w.terminated = step.terminated;
    w.truncated = step.truncated;
    w.initial_history_action = step.initial_history_action;
    if (step.terminated || step.truncated) {
      auto* final_observation = dds::resize_sequence(w.final_observation, 1);
      copy_array(step.next_actor_state, final_observation->next_actor_state);
      copy_array(step.next_critic_observation, final_observation->next_critic_observation);
    } else {
      w.final_observation._length = 0;
    }
  }
}

RejectionOr from_wire(const l2f_wire_TransitionBatch& wire, TransitionBatchHeader& header,
                      std::vector<learner::StepRecord>& steps) {
  if (wire.steps._length > kMaxStepsPerBatch)
    return reject("too_many_steps",
                  std::to_string(wire.steps._length) + " steps, at most " + std::to_string(kMaxStepsPerBatch));
  if (detail::malformed(wire.steps)) return reject("malformed_sequence", "steps has a length but no buffer");
  for (std::size_t i = 0; i < wire.steps._length; ++i)
    if (auto r = check_step(wire.steps._buffer[i], i, wire.actor_id)) return r;

  header.run_id = detail::string_or_empty(wire.run_id);
  header.actor_id = wire.actor_id;
  header.batch_sequence_number = wire.batch_sequence_number;
  header.policy_version = wire.policy_version;
  header.environment_hash = wire.environment_hash;
  header.actor_incarnation = wire.actor_incarnation;
  steps.resize(wire.steps._length);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const auto& w = wire.steps._buffer[i];
    auto& step = steps[i];
    step.actor_id = w.actor_id;
    step.env_id = w.env_id;
    step.episode_id = w.episode_id;
    step.step_in_episode = w.step_in_episode;
    copy_array(w.actor_state, step.actor_state);
    copy_array(w.critic_observation, step.critic_observation);
    copy_array(w.action, step.action);
    step.reward = w.reward;
    step.terminated = w.terminated;
    step.truncated = w.truncated;
    step.initial_history_action = w.initial_history_action;
    if (w.final_observation._length == 1) {
      copy_array(w.final_observation._buffer[0].next_actor_state, step.next_actor_state);
      copy_array(w.final_observation._buffer[0].next_critic_observation, step.next_critic_observation);
    } else {
      step.next_actor_state.fill(0);
      step.next_critic_observation.fill(0);
    }
  }
  return std::nullopt;
}

}  // namespace l2f::idl
