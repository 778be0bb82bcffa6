// TD3 (learner/include/l2f/learner/td3.hpp, FACTS.md section 4): the update schedule, clipped
// double-Q targets on hand-built batches (terminal rows bootstrap nothing, truncated rows do,
// the smaller target critic is used, target-policy noise is clipped and the action clamped),
// Polyak steps of the targets, the direction of the actor update, and determinism.
#include "../support/synthetic_replay.hpp"
#include "l2f/learner/td3.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "l2f/environment.hpp"

namespace l2f::learner {
namespace {

constexpr int kActorObs = layout::kActorObservationSize;
constexpr int kCriticObs = layout::kCriticObservationSize;

config::Td3Config small_config(int batch_size = 8) {
  config::Td3Config td3;
  td3.mutable_actor()->set_hidden_width(16);
  td3.mutable_critic()->set_hidden_width(16);
  td3.set_batch_size(static_cast<std::uint32_t>(batch_size));
  return td3;
}

Batch random_batch(int columns, Rng& rng) {
  Batch b;
  auto fill = [&](Eigen::MatrixXf& m, int rows) {
    m.resize(rows, columns);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  };
  fill(b.actor_observation, kActorObs);
  fill(b.critic_observation, kCriticObs);
  fill(b.action, 4);
  fill(b.next_actor_observation, kActorObs);
  fill(b.next_critic_observation, kCriticObs);
  b.reward = Eigen::RowVectorXf::Ones(columns);
  b.terminated = Eigen::RowVectorXf::Zero(columns);
  b.truncated = Eigen::RowVectorXf::Zero(columns);
  return b;
}

// Makes a critic output the constant c: zero last-layer weights, bias c.
void make_constant(nn::Mlp<float>& critic, float c) {
  const int last = critic.layer_count() - 1;
  critic.weights(last).setZero();
  critic.biases(last).setConstant(c);
}

// Synthetic 50-step episodes in a replay buffer (values in [-1, 1], the last step truncated).
ReplayBuffer synthetic_replay(std::size_t steps, Rng& rng) {
  ReplayBuffer replay(steps);
  EXPECT_EQ(test::add_synthetic_episodes(replay, steps, 50, test::EpisodeEnd::kTruncated, rng), steps)
      << "synthetic steps the replay buffer accepted";
  return replay;
}

TEST(Td3Targets, TerminalRowsBootstrapNothingTruncatedRowsDoAndTheSmallerCriticIsUsed) {
  Td3 agent(small_config(), kActorObs, kCriticObs, 1, 1);
  Rng rng(2);
  Batch batch = random_batch(5, rng);
  // Rows: 0 plain, 1 terminated, 2 truncated, 3 terminated with reward 0.5, 4 plain reward -2.
  batch.terminated << 0, 1, 0, 1, 0;
  batch.truncated << 0, 0, 1, 0, 0;
  batch.reward << 1, 1, 1, 0.5f, -2;
  const Eigen::MatrixXf noise = Eigen::MatrixXf::Zero(4, 5);
  const float gamma = 0.99f;
  for (const auto& [q1, q2] : {std::pair{2.0f, 3.0f}, std::pair{5.0f, -1.0f}}) {
    make_constant(agent.critic_target(0), q1);
    make_constant(agent.critic_target(1), q2);
    Eigen::RowVectorXf y;
    agent.critic_targets(batch, noise, y);
    const float m = std::min(q1, q2);
    ASSERT_EQ(y.cols(), 5);
    EXPECT_NEAR(y[0], 1 + gamma * m, 1e-6) << "plain row bootstraps from min(Q1', Q2') = " << m;
    EXPECT_NEAR(y[1], 1.0f, 1e-6) << "terminated row: y = r";
    EXPECT_NEAR(y[2], 1 + gamma * m, 1e-6) << "truncated row bootstraps (time limit is not death)";
    EXPECT_NEAR(y[3], 0.5f, 1e-6) << "terminated row: y = r";
    EXPECT_NEAR(y[4], -2 + gamma * m, 1e-6);
  }
}

TEST(Td3Targets, PerSampleMinimumOfTheTargetCriticsAtTheSmoothedAction) {
  Td3 agent(small_config(), kActorObs, kCriticObs, 3, 1);
  Rng rng(4);
  // Make the two target critics differ so that the minimum switches between them.
  for (auto& v : agent.critic_target(1).parameters()) v = static_cast<float>(rng.uniform(-0.5, 0.5));
  Batch batch = random_batch(16, rng);
  batch.terminated.setZero();
  Eigen::MatrixXf noise(4, 16);
  for (Eigen::Index i = 0; i < noise.size(); ++i) noise.data()[i] = static_cast<float>(rng.normal(0, 0.6));
  Eigen::RowVectorXf y;
  agent.critic_targets(batch, noise, y);
  // Independently: a' = clamp(actor_target(s') + clip(noise, 0.9), 1), Q' at [s'_critic; a'].
  nn::MlpWorkspace<float> ws;
  Eigen::MatrixXf a = agent.actor_target().forward(batch.next_actor_observation, ws);
  a = (a + noise.cwiseMax(-0.9f).cwiseMin(0.9f)).cwiseMax(-1.0f).cwiseMin(1.0f);
  Eigen::MatrixXf input(kCriticObs + 4, 16);
  input << batch.next_critic_observation, a;
  const Eigen::MatrixXf q1 = agent.critic_target(0).forward(input, ws);
  const Eigen::MatrixXf q2 = agent.critic_target(1).forward(input, ws);
  int first_smaller = 0;
  for (int j = 0; j < 16; ++j) {
    const float expected = 1 + 0.99f * std::min(q1(0, j), q2(0, j));
    EXPECT_NEAR(y[j], expected, 1e-5) << "column " << j << " Q1' " << q1(0, j) << " Q2' " << q2(0, j);
    first_smaller += q1(0, j) < q2(0, j);
  }
  EXPECT_GT(first_smaller, 0) << "the test needs columns where Q1' is the smaller";
  EXPECT_LT(first_smaller, 16) << "the test needs columns where Q2' is the smaller";
}

TEST(Td3Targets, TargetPolicyNoiseIsClippedAndTheActionClamped) {
  // Identity critics reading only action 0: Q'(s, a) = a_0, so y - r = gamma * a'_0.
  config::Td3Config td3 = small_config();
  td3.mutable_critic()->set_hidden_activation(config::IDENTITY);
  td3.mutable_critic()->set_hidden_layers(1);
  td3.mutable_critic()->set_hidden_width(1);
  Td3 agent(td3, kActorObs, kCriticObs, 5, 1);
  for (int i = 0; i < 2; ++i) {
    auto& c = agent.critic_target(i);
    c.parameters().setZero();
    c.weights(0)(0, kCriticObs) = 1;  // hidden = a_0
    c.weights(1)(0, 0) = 1;           // Q' = hidden
  }
  Rng rng(6);
  Batch batch = random_batch(3, rng);
  nn::MlpWorkspace<float> ws;
  const Eigen::MatrixXf a = agent.actor_target().forward(batch.next_actor_observation, ws);
  Eigen::MatrixXf noise = Eigen::MatrixXf::Zero(4, 3);
  noise(0, 0) = 0.0f;
  noise(0, 1) = 10.0f;   // clipped to +0.9, then clamped to at most 1
  noise(0, 2) = -0.5f;   // inside the clip
  Eigen::RowVectorXf y;
  agent.critic_targets(batch, noise, y);
  EXPECT_NEAR((y[0] - 1) / 0.99f, a(0, 0), 1e-5) << "no noise: the target actor's action";
  EXPECT_NEAR((y[1] - 1) / 0.99f, std::min(a(0, 1) + 0.9f, 1.0f), 1e-5) << "noise 10 clipped to 0.9, clamp at 1";
  EXPECT_NEAR((y[2] - 1) / 0.99f, std::max(a(0, 2) - 0.5f, -1.0f), 1e-5) << "noise -0.5 kept";
  noise(0, 1) = -10.0f;
  agent.critic_targets(batch, noise, y);
  EXPECT_NEAR((y[1] - 1) / 0.99f, std::max(a(0, 1) - 0.9f, -1.0f), 1e-5) << "noise -10 clipped to -0.9";
}

TEST(Td3Update, CriticStepMovesTargetsByPolyakAndLowersTheLoss) {
  Rng rng(7);
  const ReplayBuffer replay = synthetic_replay(2000, rng);
  Td3 agent(small_config(64), kActorObs, kCriticObs, 8, 2);
  const Eigen::VectorXf target_before = agent.critic_target(0).parameters();
  agent.update_critic(replay);
  const Eigen::VectorXf expected = 0.995f * target_before + 0.005f * agent.critic(0).parameters();
  EXPECT_LT((agent.critic_target(0).parameters() - expected).cwiseAbs().maxCoeff(), 1e-6f)
      << "target <- 0.995 target + 0.005 online after the Adam step";
  EXPECT_EQ(agent.critic_updates(), 1u);
  EXPECT_EQ(agent.critic_optimizer(0).step_count(), 1u);
  EXPECT_EQ(agent.actor_target().parameters(), agent.actor().parameters()) << "actor untouched by a critic update";
  // Regressing towards targets of a slowly moving network: the loss falls over updates.
  double first = 0, last = 0;
  for (int i = 0; i < 300; ++i) {
    const auto stats = agent.update_critic(replay);
    if (i < 20) first += stats.loss[0] + stats.loss[1];
    if (i >= 280) last += stats.loss[0] + stats.loss[1];
  }
  EXPECT_LT(last, 0.5 * first) << "critic loss, first 20 updates " << first << " vs last 20 " << last;
}

TEST(Td3Update, IndependentMinibatchesTrainEachCriticOnItsOwn) {
  Rng rng(13);
  const ReplayBuffer replay = synthetic_replay(2000, rng);
  // Two identical critics (and targets) stay identical on a shared minibatch and part on
  // minibatches of their own.
  for (const bool independent : {false, true}) {
    config::Td3Config config = small_config(64);
    config.set_independent_minibatches(independent);
    Td3 agent(config, kActorObs, kCriticObs, 14, 2);
    agent.critic(1).parameters() = agent.critic(0).parameters();
    agent.critic_target(1).parameters() = agent.critic_target(0).parameters();
    for (int i = 0; i < 3; ++i) agent.update_critic(replay);
    const float difference = (agent.critic(1).parameters() - agent.critic(0).parameters()).cwiseAbs().maxCoeff();
    if (independent)
      EXPECT_GT(difference, 1e-4f) << "critics trained on their own minibatches stayed equal";
    else
      EXPECT_EQ(difference, 0.0f) << "critics on one shared minibatch parted";
    EXPECT_EQ(agent.actor_may_reuse_critic_batch(), !independent);
  }
}

TEST(Td3Update, ActorStepRaisesQ1AndMovesItsTarget) {
  Rng rng(9);
  const ReplayBuffer replay = synthetic_replay(2000, rng);
  Td3 agent(small_config(128), kActorObs, kCriticObs, 10, 2);
  const Eigen::VectorXf target_before = agent.actor_target().parameters();
  const Eigen::VectorXf critic_before = agent.critic(0).parameters();
  double first = 0, last = 0;
  for (int i = 0; i < 100; ++i) {
    const double loss = agent.update_actor(replay).loss;
    if (i == 0) {
      const Eigen::VectorXf expected = 0.995f * target_before + 0.005f * agent.actor().parameters();
      EXPECT_LT((agent.actor_target().parameters() - expected).cwiseAbs().maxCoeff(), 1e-6f);
    }
    if (i < 10) first += loss;
    if (i >= 90) last += loss;
  }
  EXPECT_EQ(agent.critic(0).parameters(), critic_before) << "an actor update leaves the critic alone";
  EXPECT_LT(last, first - 0.05) << "-Q1(s, actor(s)), first 10 updates " << first << " vs last 10 " << last;
  EXPECT_EQ(agent.actor_updates(), 100u);
}

// td3.actor_objective_mean_of_critics: with two equal critics the actor's step on the mean of
// both is its step on Q1 (halving is exact in floating point); with Q2 flat (a constant) the
// action gradient is half of Q1's, so Adam's first step, which divides the gradient by its own
// size (plus epsilon), goes the same way, and the reported loss is the mean of Q1 and the
// constant; with two different critics the step differs from Q1's.
TEST(Td3Update, ActorOnTheMeanOfTheCriticsFollowsBothCritics) {
  Rng rng(11);
  const ReplayBuffer replay = synthetic_replay(2000, rng);
  config::Td3Config mean_config = small_config(64);
  mean_config.set_actor_objective_mean_of_critics(true);
  // The actor's parameters and loss after one update of an agent of `config` that `prepare` set up.
  auto actor_step = [&](const config::Td3Config& config, const std::function<void(Td3&)>& prepare) {
    Td3 agent(config, kActorObs, kCriticObs, 12, 1);
    prepare(agent);
    const double loss = agent.update_actor(replay).loss;
    return std::pair{Eigen::VectorXf(agent.actor().parameters()), loss};
  };
  auto q1_step = [&](const std::function<void(Td3&)>& prepare) { return actor_step(small_config(64), prepare); };
  auto mean_step = [&](const std::function<void(Td3&)>& prepare) { return actor_step(mean_config, prepare); };
  const auto equal_critics = [](Td3& agent) { agent.critic(1).parameters() = agent.critic(0).parameters(); };
  const auto [q1_equal, q1_equal_loss] = q1_step(equal_critics);
  const auto [mean_equal, mean_equal_loss] = mean_step(equal_critics);
  EXPECT_EQ(mean_equal, q1_equal) << "actor after one step on the mean of two equal critics and on Q1";
  EXPECT_DOUBLE_EQ(mean_equal_loss, q1_equal_loss);

  const auto flat_q2 = [](Td3& agent) { make_constant(agent.critic(1), 40.0f); };
  const auto [q1_flat, q1_flat_loss] = q1_step(flat_q2);
  const auto [mean_flat, mean_flat_loss] = mean_step(flat_q2);
  EXPECT_NEAR(mean_flat_loss, 0.5 * (q1_flat_loss - 40.0), 1e-4) << "loss on the mean of Q1 and a constant 40";
  const Eigen::VectorXf initial = Td3(small_config(64), kActorObs, kCriticObs, 12, 1).actor().parameters();
  const Eigen::VectorXf q1_move = q1_flat - initial, mean_move = mean_flat - initial;
  EXPECT_GT(q1_move.dot(mean_move) / (q1_move.norm() * mean_move.norm()), 0.99)
      << "cosine of Adam's first step on half of Q1's gradient and of its step on Q1's";

  const auto [q1_apart, q1_apart_loss] = q1_step([](Td3&) {});
  const auto [mean_apart, mean_apart_loss] = mean_step([](Td3&) {});
  EXPECT_GT((mean_apart - q1_apart).cwiseAbs().maxCoeff(), 1e-4f) << "two different critics, the same actor step";
}

// td3.final_learning_rate_fraction: linear from learning_rate at the decay start to the fraction
// at the decay end, in environment steps of the update schedule; constant by default.
TEST(Td3LearningRate, DecaysLinearlyBetweenItsStepsAndIsConstantByDefault) {
  config::Td3Config td3;
  for (std::uint64_t step : {0ull, 500000ull, 5000000ull})
    EXPECT_EQ(scheduled_learning_rate(td3, step), td3.learning_rate()) << "paper default at step " << step;
  td3.set_final_learning_rate_fraction(0.1);
  td3.set_learning_rate_decay_start_steps(200000);
  td3.set_learning_rate_decay_end_steps(1000000);
  EXPECT_DOUBLE_EQ(scheduled_learning_rate(td3, 100000), 1e-3);
  EXPECT_DOUBLE_EQ(scheduled_learning_rate(td3, 600000), 1e-3 * (1 - 0.9 * 0.5));
  EXPECT_DOUBLE_EQ(scheduled_learning_rate(td3, 1000000), 1e-4);
  EXPECT_DOUBLE_EQ(scheduled_learning_rate(td3, 3000000), 1e-4);
  // The optimizers follow it: with warm-up 0 and intervals 1 / 2, critic update k is due at step
  // k + 1 and actor update k at step 2 (k + 1).
  td3 = small_config(64);
  td3.set_final_learning_rate_fraction(0.5);
  td3.set_learning_rate_decay_start_steps(0);
  td3.set_learning_rate_decay_end_steps(100);
  td3.set_critic_warmup_steps(0);
  td3.set_actor_warmup_steps(0);
  td3.set_critic_update_interval_steps(1);
  td3.set_actor_update_interval_steps(2);
  Rng rng(5);
  const ReplayBuffer replay = synthetic_replay(1000, rng);
  Td3 agent(td3, kActorObs, kCriticObs, 6, 1);
  for (int k = 0; k < 30; ++k) agent.update_critic(replay);
  for (int k = 0; k < 20; ++k) agent.update_actor(replay);
  EXPECT_DOUBLE_EQ(agent.critic_optimizer(1).parameters().learning_rate, scheduled_learning_rate(td3, 30));
  EXPECT_DOUBLE_EQ(agent.actor_optimizer().parameters().learning_rate, scheduled_learning_rate(td3, 40));
  EXPECT_NEAR(agent.actor_optimizer().parameters().learning_rate, 1e-3 * 0.8, 1e-15);
  // td3.learning_rate_decay_actor_only: the critics keep the full rate, the actor decays as above.
  td3.set_learning_rate_decay_actor_only(true);
  Td3 actor_only(td3, kActorObs, kCriticObs, 6, 1);
  for (int k = 0; k < 30; ++k) actor_only.update_critic(replay);
  for (int k = 0; k < 20; ++k) actor_only.update_actor(replay);
  EXPECT_DOUBLE_EQ(actor_only.critic_optimizer(0).parameters().learning_rate, 1e-3) << "critic rate, actor-only decay";
  EXPECT_DOUBLE_EQ(actor_only.critic_optimizer(1).parameters().learning_rate, 1e-3);
  EXPECT_DOUBLE_EQ(actor_only.actor_optimizer().parameters().learning_rate, scheduled_learning_rate(td3, 40));
}

// td3.final_target_policy_noise_fraction: the target-policy noise std falls linearly between its
// decay steps (constant by default), and an update past the decay end to a fraction of 0 is the
// update of a run without target-policy noise, bit for bit.
TEST(Td3TargetPolicyNoise, DecaysLinearlyBetweenItsStepsAndIsConstantByDefault) {
  config::Td3Config td3;
  for (std::uint64_t step : {0ull, 500000ull, 5000000ull})
    EXPECT_EQ(scheduled_target_policy_noise_std(td3, step), 0.3) << "paper default at step " << step;
  td3.set_final_target_policy_noise_fraction(0.2);
  td3.set_target_policy_noise_decay_start_steps(200000);
  td3.set_target_policy_noise_decay_end_steps(1000000);
  EXPECT_DOUBLE_EQ(scheduled_target_policy_noise_std(td3, 100000), 0.3);
  EXPECT_DOUBLE_EQ(scheduled_target_policy_noise_std(td3, 600000), 0.3 * (1 - 0.8 * 0.5));
  EXPECT_DOUBLE_EQ(scheduled_target_policy_noise_std(td3, 1000000), 0.3 * 0.2);
  EXPECT_DOUBLE_EQ(scheduled_target_policy_noise_std(td3, 3000000), 0.3 * 0.2);

  auto config_with = [](double noise_std, double fraction) {
    config::Td3Config c = small_config(64);
    c.set_target_policy_noise_std(noise_std);
    c.set_final_target_policy_noise_fraction(fraction);
    c.set_target_policy_noise_decay_start_steps(0);
    c.set_target_policy_noise_decay_end_steps(1);
    c.set_critic_warmup_steps(0);
    c.set_critic_update_interval_steps(1);
    return c;
  };
  Rng rng(9);
  const ReplayBuffer replay = synthetic_replay(1000, rng);
  Td3 decayed(config_with(0.3, 0), kActorObs, kCriticObs, 4, 1), noiseless(config_with(0, 1), kActorObs, kCriticObs, 4, 1),
      constant(config_with(0.3, 1), kActorObs, kCriticObs, 4, 1);
  // Critic update k is due at step k + 1: from the first on, past the decay end.
  for (int k = 0; k < 5; ++k) {
    decayed.update_critic(replay);
    noiseless.update_critic(replay);
    constant.update_critic(replay);
  }
  EXPECT_EQ(decayed.critic(0).parameters(), noiseless.critic(0).parameters())
      << "critic after updates with the std decayed to 0 and with no target-policy noise";
  EXPECT_NE(constant.critic(0).parameters(), noiseless.critic(0).parameters()) << "the paper's noise changes nothing";
}

TEST(Td3Update, SameSeedAndWorkersGiveTheSameNetworksBitForBit) {
  Rng rng(11);
  const ReplayBuffer replay = synthetic_replay(1000, rng);
  Td3 a(small_config(32), kActorObs, kCriticObs, 12, 2), b(small_config(32), kActorObs, kCriticObs, 12, 2);
  for (int i = 0; i < 20; ++i) {
    a.update_critic(replay);
    b.update_critic(replay);
    if (i % 2) {
      a.update_actor(replay);
      b.update_actor(replay);
    }
  }
  EXPECT_EQ(a.actor().parameters(), b.actor().parameters());
  EXPECT_EQ(a.critic(1).parameters(), b.critic(1).parameters());
  EXPECT_EQ(a.critic_target(0).parameters(), b.critic_target(0).parameters());
  Td3 other_seed(small_config(32), kActorObs, kCriticObs, 13, 2);
  EXPECT_NE(other_seed.actor().parameters(), a.actor().parameters());
}

// The bits depend on the minibatch shares, not on the threads that run them: with the default 2
// shares one worker and two train the same networks, with either minibatch scheme; 3 shares
// need 3 threads or fewer to match, and 2 and 3 shares differ.
TEST(Td3Update, OneAndTwoWorkersTrainTheSameNetworksBitForBit) {
  Rng rng(17);
  const ReplayBuffer replay = synthetic_replay(2000, rng);
  std::vector<std::vector<float>> actors;  // uniform and recent draws must train differently
  for (const bool independent : {false, true})
  for (const double recent_fraction : {0.0, 0.5}) {
    config::Td3Config td3;
    td3.set_independent_minibatches(independent);
    td3.set_recent_sample_fraction(recent_fraction);
    td3.set_recent_sample_window_steps(300);
    Td3 one(td3, kActorObs, kCriticObs, 9, 1), two(td3, kActorObs, kCriticObs, 9, 2);
    EXPECT_EQ(one.shares(), 2);
    EXPECT_EQ(two.shares(), 2);
    const std::string run = std::string("independent minibatches ") + (independent ? "on" : "off") +
                            ", recent_sample_fraction " + std::to_string(recent_fraction);
    for (int i = 0; i < 10; ++i) {
      const CriticUpdateStats a = one.update_critic(replay), b = two.update_critic(replay);
      EXPECT_EQ(a.loss[0], b.loss[0]) << run << ", update " << i << ": critic 0 loss";
      EXPECT_EQ(a.mean_target, b.mean_target) << run << ", update " << i << ": mean target";
      if (i % 2) {
        EXPECT_EQ(one.update_actor(replay).loss, two.update_actor(replay).loss) << run << ", update " << i;
      } else if (!independent) {
        EXPECT_EQ(one.update_actor_on_critic_batch().loss, two.update_actor_on_critic_batch().loss)
            << run << ", update " << i;
      }
    }
    for (int c = 0; c < 2; ++c) {
      EXPECT_EQ(one.critic(c).parameters(), two.critic(c).parameters()) << run << ": critic " << c;
      EXPECT_EQ(one.critic_target(c).parameters(), two.critic_target(c).parameters()) << run << ": target " << c;
    }
    EXPECT_EQ(one.actor().parameters(), two.actor().parameters()) << run << ": actor";
    EXPECT_EQ(one.actor_target().parameters(), two.actor_target().parameters()) << run << ": actor target";
    const auto& p = one.actor().parameters();
    actors.emplace_back(p.data(), p.data() + p.size());
  }
  EXPECT_NE(actors[0], actors[1]) << "actor after uniform and after recent draws (shared minibatches)";
  EXPECT_NE(actors[2], actors[3]) << "actor after uniform and after recent draws (independent minibatches)";
  config::Td3Config three_shares;
  three_shares.set_update_shares(3);
  Td3 three_on_one(three_shares, kActorObs, kCriticObs, 9, 1), three_on_three(three_shares, kActorObs, kCriticObs, 9, 3),
      two_shares(config::Td3Config{}, kActorObs, kCriticObs, 9, 1), three_workers(config::Td3Config{}, kActorObs,
                                                                                   kCriticObs, 9, 3);
  EXPECT_EQ(three_workers.shares(), 3) << "more workers than td3.update_shares raise the share count";
  for (int i = 0; i < 6; ++i) {
    three_on_one.update_critic(replay);
    three_on_three.update_critic(replay);
    two_shares.update_critic(replay);
    three_workers.update_critic(replay);
  }
  EXPECT_EQ(three_on_one.critic(1).parameters(), three_on_three.critic(1).parameters())
      << "3 shares on 1 thread and on 3 (the data-parallel critic update)";
  EXPECT_EQ(three_on_one.critic(1).parameters(), three_workers.critic(1).parameters())
      << "3 shares from td3.update_shares and from 3 workers";
  EXPECT_NE(three_on_one.critic(1).parameters(), two_shares.critic(1).parameters()) << "2 and 3 shares";
  config::Td3Config too_many;
  too_many.set_batch_size(4);
  too_many.set_update_shares(4);
  EXPECT_THROW(Td3(too_many, kActorObs, kCriticObs, 9, 5), std::invalid_argument)
      << "5 workers raise 4 shares above a minibatch of 4";
  try {
    Td3(config::Td3Config{}, kActorObs, kCriticObs, 9, 0);
    ADD_FAILURE() << "0 workers accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("0 workers, need at least 1"), std::string::npos) << e.what();
  }
}

// One or two workers split the critic update by critic (each trains one critic on the whole
// minibatch); the data-parallel update is the reference it must match bit for bit, statistics
// included, with one minibatch for both critics and with one each.
TEST(Td3Update, CriticUpdateSplitByCriticMatchesTheDataParallelOneBitForBit) {
  Rng rng(21);
  const ReplayBuffer replay = synthetic_replay(2000, rng);
  for (const int workers : {1, 2}) {
    for (const bool independent : {false, true}) {
      // The paper's network widths and minibatch: the shapes at which Eigen's products take the
      // paths whose sums the split must reproduce.
      config::Td3Config td3;
      td3.set_independent_minibatches(independent);
      Td3 split(td3, kActorObs, kCriticObs, 5, workers), parallel(td3, kActorObs, kCriticObs, 5, workers);
      parallel.set_data_parallel_critic_update(true);
      const std::string run = std::to_string(workers) + " worker(s), independent minibatches " +
                              (independent ? "on" : "off");
      for (int i = 0; i < 12; ++i) {
        const CriticUpdateStats a = split.update_critic(replay), b = parallel.update_critic(replay);
        EXPECT_EQ(a.loss[0], b.loss[0]) << run << ", update " << i << ": critic 0 loss";
        EXPECT_EQ(a.loss[1], b.loss[1]) << run << ", update " << i << ": critic 1 loss";
        EXPECT_EQ(a.mean_target, b.mean_target) << run << ", update " << i << ": mean target";
        if (i % 2) {
          EXPECT_EQ(split.update_actor_on_critic_batch().loss, parallel.update_actor_on_critic_batch().loss)
              << run << ", update " << i << ": actor loss";
        }
      }
      for (int c = 0; c < 2; ++c) {
        EXPECT_EQ(split.critic(c).parameters(), parallel.critic(c).parameters()) << run << ": critic " << c;
        EXPECT_EQ(split.critic_target(c).parameters(), parallel.critic_target(c).parameters())
            << run << ": critic target " << c;
      }
      EXPECT_EQ(split.actor().parameters(), parallel.actor().parameters()) << run << ": actor";
      EXPECT_NE(split.critic(0).parameters(), Td3(td3, kActorObs, kCriticObs, 5, workers).critic(0).parameters())
          << run << ": the critics did not train";
    }
  }
}

TEST(Td3, ActMatchesTheActorForwardAndStaysInRange) {
  Td3 agent(config::Td3Config{}, kActorObs, kCriticObs, 14, 1);
  EXPECT_EQ(agent.actor().layer_count(), 3);
  EXPECT_EQ(agent.actor().layer(0).output_size, 64);
  EXPECT_EQ(agent.critic(0).input_size(), 34);
  EXPECT_EQ(agent.critic(0).output_size(), 1);
  EXPECT_EQ(agent.critic(0).layer(2).activation, nn::Activation::kIdentity);
  EXPECT_EQ(agent.actor().layer(2).activation, nn::Activation::kTanh);
  Rng rng(15);
  Eigen::VectorXf obs(kActorObs);
  for (auto& v : obs) v = static_cast<float>(rng.uniform(-3, 3));
  float action[4];
  agent.act(obs.data(), action);
  nn::MlpWorkspace<float> ws;
  const Eigen::MatrixXf expected = agent.actor().forward(obs, ws);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(action[i], expected(i, 0));
    EXPECT_LE(std::abs(action[i]), 1.0f);
  }
}

// The paper's method in miniature on a task of our own: a point mass on a line, x'' = 2 a_0,
// started at rest-ish near the centre, terminated when |x| > 1 (value grounded at zero),
// truncated after 200 steps, reward 1 everywhere. Only the termination says what is bad; the
// random initial policy leaves the interval within tens of steps, a learned one stays.
struct BalanceRun {
  double first_block_length = 0;   // mean training episode length over the first 2,000 steps
  double learned_policy_length = 0;  // mean length of 20 noise-free episodes after training
  std::string trace;               // mean training episode length per 2,000 steps
};

BalanceRun train_on_balance_task(std::uint64_t seed) {
  config::Td3Config td3;
  td3.mutable_actor()->set_hidden_width(32);
  td3.mutable_critic()->set_hidden_width(32);
  td3.set_batch_size(64);
  const int history = 0;  // no action history: the actor sees the 18 state values
  Td3 agent(td3, layout::actor_observation_size(history), kCriticObs, seed, 2);
  ReplayBuffer replay(50'000, history);
  Rng rng(seed + 1);
  const float dt = 0.05f;
  float x = 0, v = 0;
  std::uint32_t t = 0;
  std::uint64_t episode = 0;
  auto start = [&] {
    x = static_cast<float>(rng.uniform(-0.5, 0.5));
    v = static_cast<float>(rng.uniform(-0.5, 0.5));
    t = 0;
  };
  start();
  StepRecord r;
  // The task's state (x, v) in the first two slots of an observation, zeros elsewhere.
  auto put_state = [](auto& observation, float x, float v) {
    observation.fill(0);
    observation[0] = x;
    observation[1] = v;
  };
  std::vector<float> obs(18, 0.0f);
  std::vector<double> lengths;
  double length_sum = 0;
  int episodes_in_block = 0;
  for (int step = 1; step <= 16'000; ++step) {
    obs[0] = x;
    obs[1] = v;
    float a[4];
    agent.act(obs.data(), a);
    const float action = std::clamp(a[0] + 0.3f * static_cast<float>(rng.normal()), -1.0f, 1.0f);
    r.episode_id = episode;
    r.step_in_episode = t;
    put_state(r.actor_state, x, v);
    put_state(r.critic_observation, x, v);
    r.action = {action, 0, 0, 0};
    v += 2 * action * dt;
    x += v * dt;
    ++t;
    r.terminated = std::abs(x) > 1;
    r.truncated = !r.terminated && t == 200;
    put_state(r.next_actor_state, x, v);
    put_state(r.next_critic_observation, x, v);
    EXPECT_TRUE(replay.add(r));
    if (step >= 1000) {
      agent.update_critic(replay);
      if (step % 2 == 0) agent.update_actor_on_critic_batch();
    }
    if (r.terminated || r.truncated) {
      length_sum += t;
      ++episodes_in_block;
      ++episode;
      start();
    }
    if (step % 2000 == 0) {
      lengths.push_back(episodes_in_block > 0 ? length_sum / episodes_in_block : 200.0);
      length_sum = 0;
      episodes_in_block = 0;
    }
  }
  BalanceRun run;
  run.first_block_length = lengths.front();
  for (double l : lengths) run.trace += " " + std::to_string(static_cast<int>(l));
  double evaluated = 0;
  for (int e = 0; e < 20; ++e) {
    start();
    while (t < 200) {
      obs[0] = x;
      obs[1] = v;
      float a[4];
      agent.act(obs.data(), a);
      v += 2 * std::clamp(a[0], -1.0f, 1.0f) * dt;
      x += v * dt;
      ++t;
      if (std::abs(x) > 1) break;
    }
    evaluated += t;
  }
  run.learned_policy_length = evaluated / 20;
  return run;
}

// Three seeds of a few seconds each. TD3 on the constant reward swings late in training (the
// every-seed issue), and which seed swings depends on the machine's floating-point code paths,
// so two of three must hold, not one fixed seed.
TEST(Td3Learning, ConstantRewardEpisodesGetClearlyLongerOnABalanceTask) {
  int learned = 0;
  for (std::uint64_t seed : {21, 31, 41}) {
    const BalanceRun run = train_on_balance_task(seed);
    std::printf("balance task, seed %d: mean training episode length per 2,000 steps:%s; learned policy %.1f\n",
                static_cast<int>(seed), run.trace.c_str(), run.learned_policy_length);
    EXPECT_LT(run.first_block_length, 60) << "seed " << seed << ": the random policy leaves quickly; lengths:"
                                          << run.trace;
    if (run.learned_policy_length > 150) ++learned;
  }
  EXPECT_GE(learned, 2) << "seeds whose learned policy stays more than 150 of 200 steps (noise-free, 20 episodes)";
}

}  // namespace
}  // namespace l2f::learner
