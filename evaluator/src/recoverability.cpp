// Per-start recoverability search (evaluator/include/l2f/evaluator/recoverability.hpp).
#include "l2f/evaluator/recoverability.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "l2f/actor/actor.hpp"
#include "l2f/actor/evaluation.hpp"
#include "l2f/rng.hpp"

namespace l2f::evaluator {
namespace {

// Searched coordinates: log of the four gains (they span decades) and the tilt limit [rad].
constexpr int kDimensions = 5;
using Point = std::array<double, kDimensions>;

Point to_point(const GeometricControllerGains& g) {
  return {std::log(g.position_gain), std::log(g.velocity_gain), std::log(g.attitude_gain),
          std::log(g.angular_rate_gain), g.max_tilt_rad};
}

GeometricControllerGains to_gains(const Point& x) {
  GeometricControllerGains g;
  g.position_gain = static_cast<float>(std::exp(x[0]));
  g.velocity_gain = static_cast<float>(std::exp(x[1]));
  g.attitude_gain = static_cast<float>(std::exp(x[2]));
  g.angular_rate_gain = static_cast<float>(std::exp(x[3]));
  g.max_tilt_rad = static_cast<float>(std::clamp(x[4], 0.05, 1.5));
  g.torque_priority = true;
  return g;
}

// Steps flown (the terminating one included, as evaluate_policy counts them), whether the
// episode survived to the step limit, and for ranking equal flights the last distance from the
// origin [m].
struct Flight {
  QuadrotorState<float> start;  // the episode's start, as the stream drew it
  std::uint32_t steps = 0;
  bool survived = false;
  double final_distance_m = 0;
};

Flight fly(const EnvironmentParameters<float>& flown, std::uint64_t seed, int episode,
           const GeometricControllerGains& gains) {
  const BatchPolicy policy = geometric_controller(flown.dynamics, gains);
  // evaluate_policy's episode: the actor's stream Rng::derived(seed, episode) draws the start
  // and disturbance (reset), then each observation's noise (observe_actor), in this order.
  Rng rng = Rng::derived(seed, static_cast<std::uint64_t>(episode));
  QuadrotorEnvironment<float> env(flown);
  env.reset(rng, true);
  Flight flight;
  flight.start = env.state();
  Eigen::MatrixXf observation(layout::actor_observation_size(flown.action_history_length), 1), action(4, 1);
  env.observe_actor(observation.data(), rng);
  for (;;) {
    policy(observation, action);
    std::array<float, 4> a;
    for (int k = 0; k < 4; ++k) a[static_cast<std::size_t>(k)] = actor::flown_action(action(k, 0));
    const auto outcome = env.step(a);
    ++flight.steps;
    if (outcome.terminated()) break;
    const auto& p = env.state().position_m;
    flight.final_distance_m = std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]);
    if (outcome.truncated) {
      flight.survived = true;
      break;
    }
    env.observe_actor(observation.data(), rng);
  }
  return flight;
}

bool better(const Flight& a, const Flight& b) {
  if (a.survived != b.survived) return a.survived;
  return a.steps != b.steps ? a.steps > b.steps : a.final_distance_m < b.final_distance_m;
}

}  // namespace

std::uint32_t fly_start(const EnvironmentParameters<float>& parameters, const EvaluationOptions& evaluation,
                        int episode, const GeometricControllerGains& gains) {
  return fly(flown_parameters(parameters, evaluation), evaluation.seed, episode, gains).steps;
}

RecoverabilityResult search_recoverability(const EnvironmentParameters<float>& parameters,
                                           const RecoverabilityOptions& options) {
  if (options.evaluation.episodes < 1)
    throw std::invalid_argument("recoverability: episodes " + std::to_string(options.evaluation.episodes) + " < 1");
  if (options.search_rounds < 0 || options.population < 2 || options.elites < 1 || options.elites > options.population)
    throw std::invalid_argument("recoverability: need rounds >= 0 and 1 <= elites <= population, population >= 2");
  const auto flown = flown_parameters(parameters, options.evaluation);
  GeometricControllerGains initial = options.initial_gains;
  initial.torque_priority = true;
  RecoverabilityResult result;
  for (int episode = 0; episode < options.evaluation.episodes; ++episode) {
    StartRecovery start;
    start.episode = episode;
    Flight best = fly(flown, options.evaluation.seed, episode, initial);
    const auto& q = best.start.orientation;
    start.start_height_m = best.start.position_m[2];
    start.start_vertical_speed_mps = best.start.linear_velocity_mps[2];
    // The body z axis' world z component is 1 - 2 (qx^2 + qy^2).
    start.start_tilt_rad = std::acos(std::clamp(1.0f - 2.0f * (q[1] * q[1] + q[2] * q[2]), -1.0f, 1.0f));
    start.initial_steps = best.steps;
    start.initial_saved = best.survived;
    start.best_gains = initial;
    // Cross-entropy: sample around the mean, refit mean and spread to the elites (Rubinstein).
    Point mean = to_point(initial), spread{1.0, 1.0, 1.0, 1.0, 0.3};
    Rng search = Rng::derived(options.search_seed, static_cast<std::uint64_t>(episode));
    std::vector<Point> candidates(static_cast<std::size_t>(options.population));
    std::vector<Flight> flights(candidates.size());
    std::vector<std::size_t> order(candidates.size());
    for (int round = 0; round < options.search_rounds && !best.survived; ++round) {
      for (std::size_t c = 0; c < candidates.size() && !best.survived; ++c) {
        for (int d = 0; d < kDimensions; ++d)
          candidates[c][static_cast<std::size_t>(d)] = mean[static_cast<std::size_t>(d)] + spread[static_cast<std::size_t>(d)] * search.normal(0, 1);
        flights[c] = fly(flown, options.evaluation.seed, episode, to_gains(candidates[c]));
        if (better(flights[c], best)) {
          best = flights[c];
          start.best_gains = to_gains(candidates[c]);
        }
      }
      std::iota(order.begin(), order.end(), std::size_t{0});
      const auto elites = static_cast<std::ptrdiff_t>(options.elites);
      std::partial_sort(order.begin(), order.begin() + elites, order.end(),
                        [&](std::size_t a, std::size_t b) { return better(flights[a], flights[b]); });
      for (std::size_t d = 0; d < kDimensions; ++d) {
        double m = 0, v = 0;
        for (std::ptrdiff_t e = 0; e < elites; ++e) m += candidates[order[static_cast<std::size_t>(e)]][d];
        m /= static_cast<double>(elites);
        for (std::ptrdiff_t e = 0; e < elites; ++e) {
          const double x = candidates[order[static_cast<std::size_t>(e)]][d] - m;
          v += x * x;
        }
        mean[d] = m;
        spread[d] = std::max(0.03, std::sqrt(v / static_cast<double>(elites)));
      }
    }
    start.best_steps = best.steps;
    start.saved = best.survived;
    result.saved_by_initial_gains += start.initial_saved;
    result.saved += start.saved;
    result.starts.push_back(start);
  }
  return result;
}

}  // namespace l2f::evaluator
