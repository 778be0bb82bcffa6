// l2f-policy-follower: the flight-stack side of the policy topic, on the simulator. Follows
// rt/l2f/policy (or flies a saved policy.pb) through the follower's gates and flies the paper's
// airframe at 500 Hz with the history at 100 Hz (docs/reference/FACTS.md section 7).
#include <CLI/CLI.hpp>
#include <atomic>

#include "l2f/cli.hpp"
#include "l2f/follower/dds_follower.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-policy-follower: follows the policy topic through the follower's gates (checksum, "
               "architecture, layout, test vector, run, version) and flies the simulated Crazyflie with it at "
               "500 Hz, printing the position error and the policy version"};
  l2f::follower::PolicyFollowerOptions options;
  std::uint64_t pin_version = 0;
  std::string log_level = "info";
  bool as_fast_as_possible = false;
  app.add_option("--domain-id", options.domain_id, "DDS domain id")->check(CLI::Range(0u, 232u));
  app.add_option("--id", options.id, "this follower's id in the monitor's table");
  app.add_option("--pin-run", options.pinned_run, "fly only policies of this run");
  app.add_option("--pin-version", pin_version, "fly only this policy version (no swaps after it)")
      ->check(CLI::PositiveNumber);
  app.add_option("--duration-s", options.duration_s, "simulated seconds to fly (0: until Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--policy", options.policy_file, "fly this saved policy.pb instead of the topic")
      ->check(CLI::ExistingFile);
  app.add_flag("--fast", as_fast_as_possible, "do not pace the loop at the wall clock");
  app.add_option("--print-interval-s", options.print_interval_s, "simulated seconds between lines")
      ->check(CLI::PositiveNumber);
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  L2F_CLI_PARSE(app, argc, argv);
  if (pin_version > 0) options.pinned_version = pin_version;
  options.real_time = !as_fast_as_possible;

  l2f::ShutdownSignal shutdown;
  std::atomic<bool> stop{false};
  shutdown.on_request([&stop] { stop = true; });
  try {
    l2f::setup_logging("follower", options.id, log_level);
    return l2f::follower::run_policy_follower(options, stop);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
