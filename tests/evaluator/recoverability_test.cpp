// The recoverability search (evaluator/include/l2f/evaluator/recoverability.hpp): it flies the
// protocol's own episodes, and what it calls saved or lost is so.
#include "l2f/evaluator/recoverability.hpp"

#include <gtest/gtest.h>

#include "l2f/actor/evaluation.hpp"
#include "l2f/config.hpp"

namespace l2f::evaluator {
namespace {

EnvironmentParameters<float> paper() { return evaluation_parameters<float>(config::EnvironmentConfig{}); }

// Its rollout is evaluate_policy's episode i: same start, disturbance, noise draws, termination
// and step count, for every start (saved or lost) of a controller that loses some.
TEST(Recoverability, FliesExactlyTheProtocolsEpisodes) {
  GeometricControllerGains gains;
  gains.torque_priority = true;
  gains.attitude_gain = 40;  // soft attitude: loses some of the tilted starts
  EvaluationOptions options;
  options.episodes = 40;
  const auto parameters = paper();
  const auto reference = evaluate_policy(parameters, geometric_controller(parameters.dynamics, gains), options);
  int lost = 0;
  for (int i = 0; i < options.episodes; ++i) {
    const auto steps = fly_start(parameters, options, i, gains);
    EXPECT_EQ(steps, reference.episode_steps[static_cast<std::size_t>(i)]) << "steps of episode " << i;
    lost += steps < parameters.termination.episode_step_limit;
  }
  EXPECT_GT(lost, 0) << "the soft gains should lose some starts, or the comparison shows little";
}

// A start the initial gains lose and the search saves is saved by the gains it reports, and an
// airframe that cannot lift itself (thrust-to-weight below 1) has no recoverable start.
TEST(Recoverability, SavedStartsAreSavedByTheReportedGainsAndNoneOnAnAirframeThatCannotLift) {
  RecoverabilityOptions options;
  options.evaluation.episodes = 40;
  options.initial_gains.attitude_gain = 40;
  options.search_rounds = 10;
  const auto parameters = paper();
  const auto result = search_recoverability(parameters, options);
  ASSERT_EQ(result.starts.size(), 40u);
  int searched_saves = 0;
  for (const auto& s : result.starts) {
    EXPECT_GE(s.best_steps, s.initial_steps) << "start " << s.episode;
    if (!s.saved || s.initial_saved) continue;
    ++searched_saves;
    EXPECT_EQ(fly_start(parameters, options.evaluation, s.episode, s.best_gains),
              parameters.termination.episode_step_limit)
        << "start " << s.episode << " reported saved";
  }
  EXPECT_GT(searched_saves, 0) << "the search saved none of the " << 40 - result.saved_by_initial_gains
                               << " starts the soft gains lose";
  EXPECT_EQ(result.saved, 40) << "on the paper's airframe every start is recoverable";

  auto weak = parameters;
  for (auto& c : weak.dynamics.thrust_coefficients_n) c *= 0.2f;  // thrust-to-weight 2.27 * 0.2 < 1
  options.evaluation.episodes = 5;
  options.search_rounds = 3;
  const auto none = search_recoverability(weak, options);
  EXPECT_EQ(none.saved, 0) << "an airframe that cannot carry its weight kept a start in the box for 5 s";
}

TEST(Recoverability, RejectsBadOptions) {
  RecoverabilityOptions options;
  options.evaluation.episodes = 0;
  EXPECT_THROW(search_recoverability(paper(), options), std::invalid_argument);
  options.evaluation.episodes = 1;
  options.elites = options.population + 1;
  EXPECT_THROW(search_recoverability(paper(), options), std::invalid_argument);
}

}  // namespace
}  // namespace l2f::evaluator
