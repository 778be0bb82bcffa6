// A service actor follows the run's exploration-noise schedule (td3.final_exploration_noise_fraction)
// at the training step of the policy it flies: l2f-actor against a real learner whose run
// configuration decays the noise std from 0.3 to 0 over its first 200,000 steps. Every metrics
// sample the actor published pairs the std it flew with its policy's step, as the schedule says.
#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "../support/child_process.hpp"
#include "../support/dds_listener.hpp"
#include "l2f/config.hpp"

namespace l2f {
namespace {

using namespace std::chrono_literals;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 133;

TEST(ExplorationSchedule, ServiceActorFliesTheNoiseOfItsPolicysTrainingStep) {
  const std::string dir = test::scratch_directory("l2f-exploration-schedule");
  auto run_config = config::load_file(std::string(L2F_TEST_DATA_DIR) + "/configs/small.textproto");
  auto* td3 = run_config.mutable_td3();
  td3->set_final_exploration_noise_fraction(0);
  td3->set_exploration_noise_decay_start_steps(0);
  td3->set_exploration_noise_decay_end_steps(200000);
  // Small networks run at about 100,000 steps per second here: a sample every 0.05 s shows the decay.
  run_config.mutable_service()->set_metrics_interval_s(0.05);
  const std::string config_path = dir + "/decay.textproto";
  std::ofstream(config_path) << config::to_text(run_config);
  const std::string domain = std::to_string(kDomain);

  test::DdsListener listener(kDomain);
  test::ChildProcess learner({test::binary("l2f-learner"), "--config", config_path, "--run-dir", dir + "/run", "--steps",
                              "10000000", "--domain-id", domain, "--workers", "1"},
                             dir + "/learner.log");
  test::ChildProcess actor({test::binary("l2f-actor"), "--actor-id", "0", "--envs", "2", "--seed", "1", "--domain-id", domain},
                           dir + "/actor.log");

  // (policy training step, exploration std) of each actor metrics sample seen.
  std::vector<std::pair<double, double>> samples;
  const bool reached_zero = listener.wait_for(
      [&] {
        const auto m = listener.metrics("actor", "0");
        if (!m.count("policy_training_step") || !m.count("exploration_noise_std")) return false;
        const std::pair<double, double> sample{m.at("policy_training_step"), m.at("exploration_noise_std")};
        if (samples.empty() || samples.back() != sample) samples.push_back(sample);
        return sample.first >= 200000;
      },
      180s);
  ASSERT_TRUE(reached_zero) << "the actor never flew a policy of step 200,000 or later\nlearner log:\n"
                            << learner.log() << "\nactor log:\n" << actor.log();
  int decaying = 0;
  for (const auto& [step, noise_std] : samples) {
    const double expected = static_cast<float>(config::scheduled_exploration_noise_std(*td3, static_cast<std::uint64_t>(step)));
    EXPECT_NEAR(noise_std, expected, 1e-7) << "exploration noise std the actor flew with a policy of step " << step;
    decaying += noise_std > 0 && noise_std < 0.25;
  }
  EXPECT_EQ(samples.back().second, 0.0) << "std with a policy past the decay end";
  EXPECT_GT(decaying, 0) << "no sample between the start and the end of the decay (" << samples.size() << " samples)";

  actor.signal(SIGTERM);
  learner.signal(SIGTERM);
  EXPECT_TRUE(actor.wait(20s).has_value());
  EXPECT_TRUE(learner.wait(30s).has_value());
}

}  // namespace
}  // namespace l2f
