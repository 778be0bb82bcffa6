// l2f-recoverability: which starts of the evaluation protocol (FACTS.md section 9) can any
// controller save on an airframe (evaluator/include/l2f/evaluator/recoverability.hpp)?
#include <CLI/CLI.hpp>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/evaluator/recoverability.hpp"
#include "l2f/file_io.hpp"
#include "l2f/log.hpp"

namespace {

nlohmann::json gains_json(const l2f::evaluator::GeometricControllerGains& g) {
  return {{"position_gain", g.position_gain}, {"velocity_gain", g.velocity_gain}, {"attitude_gain", g.attitude_gain},
          {"angular_rate_gain", g.angular_rate_gain}, {"max_tilt_rad", g.max_tilt_rad}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"l2f-recoverability: flies the geometric controller (torque-priority mixing, observation as a policy "
               "sees it) from every start of the FACTS section 9 protocol on an airframe, searches its gains for each "
               "start it loses (cross-entropy), and reports which starts some gains save; JSON to --out or stdout"};
  std::string config_path, airframe_path, out_path;
  std::string log_level = "info";
  bool reference_rules = false;
  l2f::evaluator::RecoverabilityOptions options;
  app.add_option("--config", config_path, "run config whose environment is flown (text proto; default: the paper's, FACTS.md)");
  app.add_option("--airframe", airframe_path, "airframe to fly instead of the config's (deploy/airframes/*.textproto)");
  app.add_option("--episodes", options.evaluation.episodes, "protocol episodes (starts 0 .. N-1)")->check(CLI::Range(1, 100000));
  app.add_option("--seed", options.evaluation.seed, "evaluation seed (FACTS section 9: 0 for the test starts)");
  app.add_flag("--reference-rules", reference_rules, "fly without observation noise and disturbances (the reference's evaluation)");
  app.add_option("--rounds", options.search_rounds, "cross-entropy rounds per lost start (0: no search)")->check(CLI::Range(0, 1000));
  app.add_option("--population", options.population, "candidate gains per round")->check(CLI::Range(2, 10000));
  app.add_option("--elites", options.elites, "candidates the next round is fitted to")->check(CLI::Range(1, 10000));
  app.add_option("--search-seed", options.search_seed, "seed of the search's sampling");
  auto& g = options.initial_gains;
  app.add_option("--position-gain", g.position_gain, "initial k_p [1/s^2] (default: the benchmarks' controller)")
      ->check(CLI::PositiveNumber);
  app.add_option("--velocity-gain", g.velocity_gain, "initial k_v [1/s]")->check(CLI::PositiveNumber);
  app.add_option("--attitude-gain", g.attitude_gain, "initial k_R [1/s^2]")->check(CLI::PositiveNumber);
  app.add_option("--angular-rate-gain", g.angular_rate_gain, "initial k_w [1/s]")->check(CLI::PositiveNumber);
  app.add_option("--max-tilt", g.max_tilt_rad, "initial limit of the commanded tilt [rad]")->check(CLI::Range(0.05, 1.5));
  app.add_option("--out", out_path, "JSON result file (default: stdout)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off");
  L2F_CLI_PARSE(app, argc, argv);
  try {
    l2f::setup_logging("recoverability", "", log_level);
    l2f::config::EnvironmentConfig environment;
    if (!config_path.empty()) environment = l2f::config::load_file(config_path).environment();
    if (!airframe_path.empty()) *environment.mutable_dynamics() = l2f::config::load_airframe_file(airframe_path);
    if (reference_rules) options.evaluation.observation_noise = options.evaluation.disturbances = false;
    spdlog::info("{} starts of seed {} on {}, up to {} x {} candidate gains per lost start", options.evaluation.episodes,
                 options.evaluation.seed, airframe_path.empty() ? "the config's airframe" : airframe_path, options.search_rounds,
                 options.population);
    const auto result = l2f::evaluator::search_recoverability(l2f::evaluation_parameters<float>(environment), options);
    nlohmann::json out = {{"config", config_path.empty() ? nlohmann::json(nullptr) : nlohmann::json(config_path)},
                          {"airframe", airframe_path.empty() ? nlohmann::json(nullptr) : nlohmann::json(airframe_path)},
                          {"episodes", options.evaluation.episodes},
                          {"seed", options.evaluation.seed},
                          {"reference_rules", reference_rules},
                          {"saved_by_initial_gains", result.saved_by_initial_gains},
                          {"saved", result.saved},
                          {"initial_gains", gains_json(options.initial_gains)}};
    nlohmann::json lost = nlohmann::json::array(), starts = nlohmann::json::array();
    for (const auto& s : result.starts) {
      if (!s.saved) lost.push_back(s.episode);
      if (s.initial_saved) continue;
      spdlog::info("start {} (height {:.2f} m, vertical speed {:.2f} m/s, tilt {:.0f} deg): initial gains {} steps, {} {} steps",
                   s.episode, s.start_height_m, s.start_vertical_speed_mps, s.start_tilt_rad * 57.29578f, s.initial_steps,
                   s.saved ? "saved by searched gains," : "best searched gains", s.best_steps);
      starts.push_back({{"episode", s.episode},
                        {"initial_steps", s.initial_steps},
                        {"best_steps", s.best_steps},
                        {"saved", s.saved},
                        {"best_gains", gains_json(s.best_gains)},
                        {"start_height_m", s.start_height_m},
                        {"start_vertical_speed_mps", s.start_vertical_speed_mps},
                        {"start_tilt_rad", s.start_tilt_rad}});
    }
    out["lost"] = lost;
    out["starts_lost_by_initial_gains"] = starts;
    spdlog::info("saved {} of {} starts ({} by the initial gains)", result.saved, options.evaluation.episodes,
                 result.saved_by_initial_gains);
    const std::string text = out.dump(2) + "\n";
    if (out_path.empty())
      std::fwrite(text.data(), 1, text.size(), stdout);
    else
      l2f::write_file_atomically(out_path, text);
    return l2f::cli::kSuccess;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return l2f::cli::kRuntimeFailure;
  }
}
