// The single-process trainer (learner/include/l2f/learner/trainer.hpp): N steps, checkpoint,
// resume for M equals N + M straight, bit for bit (networks, optimizers, RNGs, episode, replay);
// the outputs of train(). (The learning test on a small task of its own is in td3_test.cpp.)
#include "l2f/learner/trainer.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "l2f/config.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/policy.hpp"
#include "../support/scratch_directory.hpp"

namespace l2f::learner {
namespace {

namespace fs = std::filesystem;

std::string temp_dir(const std::string& name) {
  return test::scratch_directory("l2f_trainer_test-" + name);
}

// Small networks and early, frequent updates: a few thousand steps exercise every part.
config::RunConfig small_config() {
  config::RunConfig c;
  auto* td3 = c.mutable_td3();
  td3->mutable_actor()->set_hidden_width(16);
  td3->mutable_critic()->set_hidden_width(16);
  td3->set_batch_size(32);
  td3->set_critic_warmup_steps(300);
  td3->set_actor_warmup_steps(500);
  td3->set_critic_update_interval_steps(2);
  td3->set_actor_update_interval_steps(4);
  td3->set_replay_capacity(1500);  // wraps around within the run
  return c;
}

TrainerOptions options(const config::RunConfig& config, int workers) {
  TrainerOptions o;
  o.config = config;
  o.seed = 42;
  o.workers = workers;
  o.run_id = "trainer-test";
  return o;
}

// Everything that must match, with the wall time (the only inexact field) cleared.
std::string state_bytes(const Trainer& t) {
  auto header = t.checkpoint_header();
  header.mutable_trainer()->clear_wall_s();
  std::string bytes = header.SerializeAsString();
  t.replay().save([&](const std::string& record) { bytes += record; });
  return bytes;
}

// With dynamics randomization the episode in progress also carries its sampled airframe.
config::RunConfig small_config(bool randomized) {
  config::RunConfig c = small_config();
  if (randomized) {
    auto* r = c.mutable_environment()->mutable_dynamics_randomization();
    r->set_mass_scale_min(0.9);
    r->set_mass_scale_max(1.2);
    r->set_motor_falling_time_constant_scale_min(1);
    r->set_motor_falling_time_constant_scale_max(4);
    r->set_initial_throttle_min(0.5);
    r->set_initial_throttle_max(0.85);
  }
  return c;
}

class TrainerResume : public ::testing::TestWithParam<std::tuple<int, bool>> {};

TEST_P(TrainerResume, NStepsThenResumeForMEqualsNPlusMStraight) {
  const auto [workers, randomized] = GetParam();
  const std::uint64_t n = 1234, m = 1100;  // N is mid-episode and between update steps
  Trainer straight(options(small_config(randomized), workers));
  straight.run_until(n + m, 0, nullptr);
  ASSERT_GT(straight.td3().actor_updates(), 100u) << "the test must cover actor updates after the resume";

  Trainer first(options(small_config(randomized), workers));
  first.run_until(n, 0, nullptr);
  ASSERT_GT(first.environment().step_count(), 0u) << "the checkpoint should fall inside an episode";
  if (randomized) {
    ASSERT_NE(first.environment().dynamics_sample().mass_scale, 1.0f) << "the episode must run on a sampled airframe";
  }
  const std::string path =
      temp_dir("resume_" + std::to_string(workers) + (randomized ? "_randomized" : "")) + "/checkpoint.pb";
  first.write_checkpoint(path, true);
  const auto resumed = Trainer::resume(path);
  EXPECT_EQ(resumed->steps(), n);
  EXPECT_EQ(state_bytes(*resumed), state_bytes(first)) << "the resumed trainer is the one that was saved";
  resumed->run_until(n + m, 0, nullptr);
  EXPECT_EQ(resumed->steps(), straight.steps());
  EXPECT_EQ(resumed->td3().actor().parameters(), straight.td3().actor().parameters()) << "actor, bit for bit";
  EXPECT_EQ(resumed->td3().critic(1).parameters(), straight.td3().critic(1).parameters());
  EXPECT_EQ(resumed->td3().critic_updates(), straight.td3().critic_updates());
  EXPECT_EQ(resumed->episodes_finished(), straight.episodes_finished());
  EXPECT_TRUE(state_bytes(*resumed) == state_bytes(straight)) << "whole state (networks, Adam, RNGs, episode, replay)";
}

INSTANTIATE_TEST_SUITE_P(WorkersAndRandomization, TrainerResume,
                         ::testing::Combine(::testing::Values(1, 2), ::testing::Bool()));

// The bits depend on the minibatch shares (td3.update_shares, 2), not on the threads: a 2-worker
// checkpoint resumed with 1 worker ends where the 2-worker run straight through ends; 3 workers
// would need 3 shares and are refused by name.
TEST(Trainer, ResumeWithAnotherWorkerCountUpToTheSharesContinuesBitForBit) {
  const std::uint64_t n = 1234, m = 1100;
  Trainer straight(options(small_config(false), 2));
  straight.run_until(n + m, 0, nullptr);
  Trainer first(options(small_config(false), 2));
  first.run_until(n, 0, nullptr);
  const std::string path = temp_dir("resume_other_workers") + "/checkpoint.pb";
  first.write_checkpoint(path, true);
  const auto resumed = Trainer::resume(path, 1);
  EXPECT_EQ(resumed->td3().workers(), 1);
  resumed->run_until(n + m, 0, nullptr);
  EXPECT_EQ(resumed->td3().actor().parameters(), straight.td3().actor().parameters())
      << "actor after resuming a 2-worker run with 1 worker";
  EXPECT_EQ(resumed->td3().critic_target(0).parameters(), straight.td3().critic_target(0).parameters());
  EXPECT_EQ(resumed->td3().critic_optimizer(1).second_moment(), straight.td3().critic_optimizer(1).second_moment());
  try {
    Trainer::resume(path, 3);
    ADD_FAILURE() << "a 2-share checkpoint was resumed with 3 workers";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("2 minibatch shares, this learner has 3"), std::string::npos) << e.what();
  }
  // A file that asks for more threads than any process may start is refused before any starts.
  auto header = first.checkpoint_header();
  header.mutable_trainer()->set_workers(1'000'000);
  const std::string forged = temp_dir("resume_forged_workers") + "/checkpoint.pb";
  learner::write_checkpoint(forged, header, nullptr);
  try {
    Trainer::resume(forged);
    ADD_FAILURE() << "a checkpoint asking for 1,000,000 update workers was resumed";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("1000000 update workers, more than 64"), std::string::npos) << e.what();
  }
}

// td3.final_exploration_noise_fraction in l2f-train: with the noise decaying to 0 over the first
// 100 steps (and no update yet, so one fixed actor), each of those 100 steps flew an action off
// the actor's, and every later one the actor's own; the paper's constant std flies none.
TEST(Trainer, ExplorationNoiseFollowsItsSchedule) {
  auto count_off_policy = [](const config::RunConfig& config) {
    Trainer trainer(options(config, 1));
    for (int t = 0; t < 250; ++t) trainer.step();
    const auto& replay = trainer.replay();
    std::vector<std::size_t> all(replay.sampleable());
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
    Batch batch;
    replay.gather(all, batch);
    nn::MlpWorkspace<float> workspace;
    const Eigen::MatrixXf policy = trainer.td3().actor().forward(batch.actor_observation, workspace);
    std::size_t off = 0;
    for (Eigen::Index j = 0; j < batch.action.cols(); ++j)
      off += ((batch.action.col(j) - policy.col(j).cwiseMax(-1.0f).cwiseMin(1.0f)).cwiseAbs().maxCoeff() > 1e-5f);
    return std::pair{off, all.size()};
  };
  auto config = small_config();
  const auto [constant_off, constant_all] = count_off_policy(config);
  EXPECT_EQ(constant_off, constant_all) << "transitions off the actor's action with the paper's constant noise";
  config.mutable_td3()->set_final_exploration_noise_fraction(0);
  config.mutable_td3()->set_exploration_noise_decay_start_steps(0);
  config.mutable_td3()->set_exploration_noise_decay_end_steps(100);
  const auto [decayed_off, decayed_all] = count_off_policy(config);
  EXPECT_GE(decayed_all, 240u);
  EXPECT_EQ(decayed_off, 100u) << "transitions off the actor's action with the noise gone after step 100";
}

TEST(Trainer, ResumeWithoutReplayStartsFromAnEmptyBuffer) {
  Trainer t(options(small_config(), 1));
  t.run_until(700, 0, nullptr);
  const std::string path = temp_dir("no_replay") + "/checkpoint.pb";
  t.write_checkpoint(path, false);
  const auto resumed = Trainer::resume(path);
  EXPECT_EQ(resumed->replay().size(), 0u);
  EXPECT_EQ(resumed->td3().actor().parameters(), t.td3().actor().parameters());
  resumed->run_until(900, 0, nullptr);
  EXPECT_EQ(resumed->steps(), 900u);
}

// A checkpoint whose actor state was tampered with (its CRCs made valid again by writing it
// through write_checkpoint) is refused with a CheckpointError naming what is wrong, never
// flown: the actor's state is restored as stored, not replayed.
TEST(Trainer, ResumeRefusesATamperedEnvironmentState) {
  Trainer t(options(small_config(), 1));
  t.run_until(400, 0, nullptr);
  const auto good = t.checkpoint_header();
  ASSERT_EQ(good.trainer().environments_size(), 1);
  const std::string dir = temp_dir("tampered");
  const std::vector<std::pair<std::string, std::function<void(checkpoint::ActorEnvironmentState&)>>> tamperings{
      {"malformed state", [](auto& e) { e.mutable_state()->RemoveLast(); }},
      {"malformed action history", [](auto& e) { e.add_action_history(0); }},
      {"malformed actor observation", [](auto& e) { e.mutable_actor_observation()->RemoveLast(); }},
      {"non-finite value", [](auto& e) { e.set_state(0, std::nanf("")); }},
      {"non-finite value", [](auto& e) { e.set_actor_observation(3, INFINITY); }},
      {"past the episode step limit", [](auto& e) { e.set_step_count(500); }},
      {"non-positive dynamics factor", [](auto& e) {
         e.clear_dynamics_sample();
         for (float f : {1.0f, -1.0f, 1.0f, 1.0f, 1.0f}) e.add_dynamics_sample(f);
       }},
      {"malformed dynamics sample", [](auto& e) { e.add_dynamics_sample(1); }},
  };
  for (const auto& [expected, tamper] : tamperings) {
    auto header = good;
    tamper(*header.mutable_trainer()->mutable_environments(0));
    const std::string path = dir + "/checkpoint.pb";
    learner::write_checkpoint(path, header, nullptr);
    try {
      Trainer::resume(path);
      ADD_FAILURE() << "a checkpoint with a " << expected << " was resumed";
    } catch (const CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos)
          << "error for a " << expected << ": " << e.what();
    }
  }
  // The episode statistics: the reasons' counts must be five and sum to the terminations.
  ASSERT_GT(good.trainer().statistics_since_record().terminated(), 0u);
  ASSERT_EQ(good.trainer().statistics_since_record().terminated_by_reason_size(), 5);
  const std::vector<std::pair<std::string, std::function<void(checkpoint::ActorStatisticsState&)>>> statistics{
      {"termination reasons", [](auto& s) { s.add_terminated_by_reason(0); }},
      {"terminations by reason", [](auto& s) { s.set_terminated_by_reason(0, s.terminated_by_reason(0) + 1); }},
      // Counts that sum to the terminations only modulo 2^64.
      {"terminations by reason", [](auto& s) {
         s.set_terminated_by_reason(1, s.terminated_by_reason(1) + (std::uint64_t{1} << 63));
         s.set_terminated_by_reason(2, s.terminated_by_reason(2) + (std::uint64_t{1} << 63));
       }},
  };
  for (const auto& [expected, tamper] : statistics) {
    auto header = good;
    tamper(*header.mutable_trainer()->mutable_statistics_since_record());
    learner::write_checkpoint(dir + "/statistics.pb", header, nullptr);
    try {
      Trainer::resume(dir + "/statistics.pb");
      ADD_FAILURE() << "a checkpoint with tampered " << expected << " was resumed";
    } catch (const CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << "error for " << expected << ": " << e.what();
    }
  }
  auto older = good;
  older.mutable_trainer()->mutable_statistics_since_record()->clear_terminated_by_reason();
  learner::write_checkpoint(dir + "/older.pb", older, nullptr);
  EXPECT_NO_THROW(Trainer::resume(dir + "/older.pb")) << "a checkpoint from before the reasons were counted";

  auto two = good;
  *two.mutable_trainer()->add_environments() = good.trainer().environments(0);
  learner::write_checkpoint(dir + "/two.pb", two, nullptr);
  EXPECT_THROW(Trainer::resume(dir + "/two.pb"), CheckpointError) << "two environments for a one-environment trainer";
}

TEST(Trainer, TrainWritesPolicyCheckpointAndCurve) {
  const std::string dir = temp_dir("outputs");
  Trainer t(options(small_config(), 2));
  TrainOutputs out;
  out.directory = dir;
  out.total_steps = 2500;
  out.curve_interval_steps = 500;
  out.checkpoint_interval_steps = 1000;
  out.checkpoints_kept = 1;
  out.durable_checkpoints = false;
  out.evaluation.episodes = 4;
  // A stand-in validation (l2f-train --keep-best-every runs the evaluator's): its survival goes
  // into the curve record of the same step and those after it.
  out.validation_interval_steps = 1000;
  out.on_validation_point = [](Trainer& trainer) { trainer.note_validation(0.25 * double(trainer.steps()) / 1000); };
  const TrainResult result = train(t, out);
  EXPECT_EQ(result.steps, 2500u);
  ASSERT_TRUE(result.evaluation.has_value());
  EXPECT_EQ(result.evaluation->episodes, 4);
  const auto snapshot = policy::load_snapshot(dir + "/policy.pb");
  EXPECT_EQ(snapshot.training_step(), 2500u);
  EXPECT_EQ(snapshot.run_id(), "trainer-test");
  EXPECT_GE(snapshot.policy_version(), 1u);
  // The deployed network is the Polyak-averaged actor target (TrainerOptions default).
  EXPECT_EQ(policy::network_from_snapshot(snapshot).parameters(), t.td3().actor_target().parameters());
  EXPECT_NE(t.td3().actor_target().parameters(), t.td3().actor().parameters());
  EXPECT_EQ(read_checkpoint(dir + "/checkpoint.pb", nullptr).trainer().environment_steps(), 2500u);
  const auto periodic = list_periodic_checkpoints(dir + "/checkpoints");
  ASSERT_EQ(periodic.size(), 1u) << "newest periodic checkpoint only";
  EXPECT_NE(periodic[0].find("checkpoint-000000002000.pb"), std::string::npos) << periodic[0];
  // Written in the background while training went on to 2,500 steps: the state of step 2,000.
  ReplayBuffer periodic_replay(t.replay().capacity(), t.replay().action_history_length());
  const auto periodic_header = read_checkpoint(periodic[0], &periodic_replay);
  EXPECT_EQ(periodic_header.trainer().environment_steps(), 2000u);
  EXPECT_EQ(periodic_replay.total_added(), 2000u);
  std::ifstream curve(dir + "/curve.jsonl");
  std::string line;
  std::vector<nlohmann::json> records;
  while (std::getline(curve, line)) records.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(records.size(), 5u);
  EXPECT_EQ(records[0]["step"], 500);
  EXPECT_EQ(records[4]["step"], 2500);
  EXPECT_GT(records[4]["critic_updates"].get<int>(), 0);
  EXPECT_TRUE(records[0]["mean_episode_steps"].is_number());
  EXPECT_TRUE(records[0].contains("wall_s"));
  for (const auto& column : curve_columns())
    EXPECT_TRUE(records[4].contains(column)) << column << " missing in curve.jsonl: " << records[4].dump();
  EXPECT_TRUE(records[4]["critic_loss"].is_number()) << records[4].dump();
  // The networks' diagnostics once the critics train (warm-up: 300 steps), none before.
  {
    Trainer fresh(options(small_config(), 1));
    for (int k = 0; k < 100; ++k) fresh.step();
    const CurveRecord before = fresh.take_curve_record();
    EXPECT_TRUE(std::isnan(before.start_q_mean) && std::isnan(before.actor_saturation)) << "before the warm-up";
  }
  for (std::size_t k = 0; k < records.size(); ++k) {
    const auto& r = records[k];
    ASSERT_TRUE(r["start_q_mean"].is_number() && r["actor_saturation"].is_number() && r["mean_target_q"].is_number())
        << r.dump();
    EXPECT_LE(r["start_q_min"].get<double>(), r["start_q_mean"].get<double>()) << r.dump();
    EXPECT_GE(r["actor_saturation"].get<double>(), 0.0) << r.dump();
    EXPECT_LE(r["actor_saturation"].get<double>(), 1.0) << r.dump();
  }
  EXPECT_NE(records[0]["start_q_mean"], records[4]["start_q_mean"]) << "the start Q moves as the critics learn";
  // Every episode that ended is counted once, under its termination reason or as truncated.
  for (const auto& r : records) {
    double ended = 0;
    for (const char* column : {"episodes_terminated_position", "episodes_terminated_linear_velocity",
                               "episodes_terminated_angular_velocity", "episodes_terminated_position_error_integral",
                               "episodes_terminated_orientation_error_integral", "episodes_truncated"}) {
      ASSERT_TRUE(r[column].is_number()) << column << ": " << r.dump();
      ended += r[column].get<double>();
    }
    EXPECT_EQ(ended, r["episodes"].get<double>()) << "episodes by how they ended against episodes: " << r.dump();
  }
  EXPECT_TRUE(records[0]["validation_survival_rate"].is_null()) << records[0].dump();
  EXPECT_EQ(records[1]["validation_survival_rate"], 0.25) << "validated at step 1000: " << records[1].dump();
  EXPECT_EQ(records[2]["validation_survival_rate"], 0.25) << records[2].dump();
  EXPECT_EQ(records[3]["validation_survival_rate"], 0.5) << "validated at step 2000: " << records[3].dump();
  EXPECT_EQ(records[4]["validation_survival_rate"], 0.5) << "no validation at the last step: " << records[4].dump();
  EXPECT_TRUE(records[1]["transitions_per_s"].is_number()) << records[1].dump();
  std::ifstream csv(dir + "/curve.csv");
  int csv_lines = 0;
  for (std::string row; std::getline(csv, row);) ++csv_lines;
  EXPECT_EQ(csv_lines, 6) << "curve.csv: a header and one row per record";
}

// deploy/configs/precise.textproto may differ from the paper's run only in the termination
// settings and the initial-state distribution, and keeps the constant reward (issue 3).
TEST(Configs, PreciseDiffersFromThePaperOnlyInTerminationAndInitialState) {
  auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto precise = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/precise.textproto");
  EXPECT_EQ(precise.environment().reward().constant_reward(), 1.0);
  EXPECT_FALSE(precise.environment().reward().zero_on_termination());
  EXPECT_NE(config::environment_hash(precise.environment()), config::environment_hash(paper.environment()))
      << "precise must change something";
  for (auto* c : {&paper, &precise}) {
    c->mutable_environment()->clear_termination();
    c->mutable_environment()->clear_initial_state();
  }
  EXPECT_EQ(config::environment_hash(precise.environment()), config::environment_hash(paper.environment()))
      << "environments differ outside termination and initial_state";
  EXPECT_EQ(precise.td3().SerializeAsString(), paper.td3().SerializeAsString()) << "td3 settings differ";
  EXPECT_EQ(precise.total_steps(), paper.total_steps());
}

// deploy/configs/<longer>.textproto is deploy/configs/<base>.textproto trained `factor` times as
// long, and nothing else.
void expect_longer_and_nothing_else(const std::string& base_name, const std::string& longer_name,
                                    std::uint64_t factor) {
  const auto base = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/" + base_name + ".textproto");
  auto longer = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/" + longer_name + ".textproto");
  EXPECT_EQ(longer.total_steps(), factor * base.total_steps())
      << longer_name << " total_steps vs " << base_name << "'s";
  longer.set_total_steps(base.total_steps());
  EXPECT_EQ(longer.SerializeAsString(), base.SerializeAsString())
      << longer_name << " differs from " << base_name << " in more than its length";
}

TEST(Configs, Paper2mDiffersFromThePaperOnlyInTheStepCount) {
  expect_longer_and_nothing_else("paper", "paper-2m", 2);
}

// deploy/train.sh's default.
TEST(Configs, Precise2mDiffersFromPreciseOnlyInTheStepCount) {
  expect_longer_and_nothing_else("precise", "precise-2m", 2);
}

// deploy/configs/robust-grace-2m.textproto is robust.textproto with a 1 s error-integral grace
// period, trained twice as long, and nothing else.
TEST(Configs, RobustGrace2mIsRobustWithAGracePeriodTrainedTwiceAsLong) {
  const auto robust = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/robust.textproto");
  auto grace = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/robust-grace-2m.textproto");
  EXPECT_EQ(robust.environment().termination().error_integral_grace_s(), 0.0);
  EXPECT_EQ(grace.environment().termination().error_integral_grace_s(), 1.0);
  EXPECT_EQ(grace.total_steps(), 2 * robust.total_steps());
  grace.mutable_environment()->mutable_termination()->clear_error_integral_grace_s();
  grace.set_total_steps(robust.total_steps());
  EXPECT_EQ(grace.SerializeAsString(), robust.SerializeAsString())
      << "robust-grace-2m differs from robust in more than its grace period and length";
}

TEST(Configs, RobustGrace4mDiffersFromRobustGrace2mInTheStepCountAndSelectsOnTheHeavyAirframe) {
  const std::string root = std::string(L2F_SOURCE_DIR) + "/deploy/";
  auto longer = config::load_file(root + "configs/robust-grace-4m.textproto");
  ASSERT_EQ(longer.selection().validation_airframes_size(), 1) << "robust-grace-4m's validation airframes";
  EXPECT_EQ(longer.selection().validation_airframes(0).SerializeAsString(),
            config::load_airframe_file(root + "airframes/crazyflie-heavy.textproto").SerializeAsString())
      << "robust-grace-4m's validation airframe is not deploy/airframes/crazyflie-heavy.textproto";
  // Its survival floors: the delivered policy's 0.99 on the paper airframe, and 0.95 with one
  // episode of margin on the heavier one (the header says why).
  EXPECT_DOUBLE_EQ(longer.selection().min_survival_rate(), 0.99);
  EXPECT_DOUBLE_EQ(longer.selection().min_airframe_survival_rate(), 0.96);
  const auto base = config::load_file(root + "configs/robust-grace-2m.textproto");
  EXPECT_EQ(longer.total_steps(), 2 * base.total_steps());
  longer.set_total_steps(base.total_steps());
  longer.clear_selection();
  EXPECT_EQ(longer.SerializeAsString(), base.SerializeAsString())
      << "robust-grace-4m differs from robust-grace-2m in more than its length and validation airframes";
}

// deploy/configs/reference.textproto is the paper's run with the reference code's three loop
// details and nothing else (its header says which).
TEST(Configs, ReferenceDiffersFromThePaperOnlyInTheReferenceLoopDetails) {
  auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto reference = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/reference.textproto");
  EXPECT_TRUE(reference.environment().reward().zero_on_termination());
  EXPECT_TRUE(reference.td3().independent_minibatches());
  EXPECT_EQ(reference.td3().actor().hidden_activation(), config::FAST_TANH);
  EXPECT_EQ(reference.td3().critic().hidden_activation(), config::FAST_TANH);
  reference.mutable_environment()->mutable_reward()->set_zero_on_termination(false);
  reference.mutable_td3()->clear_independent_minibatches();
  reference.mutable_td3()->clear_actor();
  reference.mutable_td3()->clear_critic();
  EXPECT_EQ(config::environment_hash(reference.environment()), config::environment_hash(paper.environment()));
  EXPECT_EQ(reference.td3().SerializeAsString(), paper.td3().SerializeAsString()) << "td3 settings differ elsewhere";
  EXPECT_EQ(reference.total_steps(), paper.total_steps());
}

// The candidate configs of the every-seed study: deploy/configs/<name>.textproto is the paper's
// run with only the named td3 fields set (they are cleared, then everything must equal).
void expect_the_paper_but_td3(const std::string& name, const std::vector<std::string>& td3_fields) {
  const auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto candidate = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/" + name + ".textproto");
  auto* td3 = candidate.mutable_td3();
  for (const auto& field : td3_fields) {
    const auto* descriptor = td3->GetDescriptor()->FindFieldByName(field);
    ASSERT_NE(descriptor, nullptr) << field;
    EXPECT_TRUE(td3->GetReflection()->HasField(*td3, descriptor)) << name << " does not set td3." << field;
    td3->GetReflection()->ClearField(td3, descriptor);
  }
  EXPECT_EQ(config::environment_hash(candidate.environment()), config::environment_hash(paper.environment())) << name;
  EXPECT_EQ(candidate.td3().SerializeAsString(), paper.td3().SerializeAsString()) << name << ": td3 differs elsewhere";
  EXPECT_EQ(candidate.total_steps(), paper.total_steps()) << name;
}

TEST(Configs, PaperTargetNoiseDecayDiffersFromThePaperOnlyInTheNoiseDecay) {
  const auto decay =
      config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-target-noise-decay.textproto");
  EXPECT_DOUBLE_EQ(scheduled_target_policy_noise_std(decay.td3(), 300000), 0.3);
  EXPECT_NEAR(scheduled_target_policy_noise_std(decay.td3(), 900000), 0.03, 1e-12);
  expect_the_paper_but_td3("paper-target-noise-decay", {"final_target_policy_noise_fraction",
                                                        "target_policy_noise_decay_start_steps",
                                                        "target_policy_noise_decay_end_steps"});
}

TEST(Configs, PaperExplorationDecayDiffersFromThePaperOnlyInTheExplorationNoiseDecay) {
  const auto decay =
      config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-exploration-decay.textproto");
  EXPECT_DOUBLE_EQ(config::scheduled_exploration_noise_std(decay.td3(), 300000), 0.3);
  EXPECT_NEAR(config::scheduled_exploration_noise_std(decay.td3(), 900000), 0.1, 1e-6);
  expect_the_paper_but_td3("paper-exploration-decay", {"final_exploration_noise_fraction",
                                                       "exploration_noise_decay_start_steps",
                                                       "exploration_noise_decay_end_steps"});
}

TEST(Configs, PaperCriticMeanDiffersFromThePaperOnlyInTheActorObjective) {
  expect_the_paper_but_td3("paper-critic-mean", {"actor_objective_mean_of_critics"});
}

TEST(Configs, Paper2xUpdatesDiffersFromThePaperOnlyInTheUpdateIntervals) {
  const auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto twice = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-2x-updates.textproto");
  EXPECT_EQ(twice.td3().critic_update_interval_steps(), paper.td3().critic_update_interval_steps() / 2);
  EXPECT_EQ(twice.td3().actor_update_interval_steps(), paper.td3().actor_update_interval_steps() / 2);
  // paper.textproto spells the intervals out: the candidate's are set back to them, not cleared.
  twice.mutable_td3()->set_critic_update_interval_steps(paper.td3().critic_update_interval_steps());
  twice.mutable_td3()->set_actor_update_interval_steps(paper.td3().actor_update_interval_steps());
  EXPECT_EQ(twice.SerializeAsString(), paper.SerializeAsString()) << "paper-2x-updates differs elsewhere";
}

TEST(Configs, PaperReplay150kDiffersFromThePaperOnlyInTheReplayCapacity) {
  const auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto candidate = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-replay-150k.textproto");
  EXPECT_EQ(candidate.td3().replay_capacity(), 150000u) << "paper-replay-150k's replay capacity";
  EXPECT_LT(candidate.td3().replay_capacity(), candidate.total_steps())
      << "paper-replay-150k's replay must overwrite its oldest steps within the run";
  // paper.textproto spells the capacity out: the candidate's is set back to it, not cleared.
  candidate.mutable_td3()->set_replay_capacity(paper.td3().replay_capacity());
  EXPECT_EQ(candidate.SerializeAsString(), paper.SerializeAsString()) << "paper-replay-150k differs elsewhere";
}

TEST(Configs, PaperRecentDiffersFromThePaperOnlyInItsRecentDraws) {
  const auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto candidate = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-recent.textproto");
  EXPECT_GT(candidate.td3().recent_sample_fraction(), 0) << "paper-recent's recent_sample_fraction";
  EXPECT_LT(candidate.td3().recent_sample_window_steps(), candidate.td3().replay_capacity())
      << "paper-recent's window must be a part of its buffer";
  EXPECT_EQ(candidate.td3().replay_capacity(), paper.td3().replay_capacity()) << "paper-recent forgets nothing more";
  candidate.mutable_td3()->clear_recent_sample_fraction();
  candidate.mutable_td3()->clear_recent_sample_window_steps();
  EXPECT_EQ(candidate.SerializeAsString(), paper.SerializeAsString()) << "paper-recent differs elsewhere";
}

TEST(Configs, PaperContinueDiffersFromThePaperOnlyInContinuingAfterAnErrorIntegral) {
  const auto paper = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper.textproto");
  auto candidate = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-continue.textproto");
  EXPECT_TRUE(candidate.environment().termination().continue_after_error_integral_termination());
  candidate.mutable_environment()->mutable_termination()->clear_continue_after_error_integral_termination();
  EXPECT_EQ(candidate.SerializeAsString(), paper.SerializeAsString()) << "paper-continue differs elsewhere";
  EXPECT_NE(config::environment_hash(paper.environment()),
            config::environment_hash(config::load_file(std::string(L2F_SOURCE_DIR) +
                                                       "/deploy/configs/paper-continue.textproto")
                                         .environment()))
      << "a policy trained with the option is of another environment";
}

TEST(Configs, PaperActorRateDecayDiffersFromThePaperOnlyInTheActorsRate) {
  const auto decay = config::load_file(std::string(L2F_SOURCE_DIR) + "/deploy/configs/paper-actor-rate-decay.textproto");
  EXPECT_TRUE(decay.td3().learning_rate_decay_actor_only());
  EXPECT_DOUBLE_EQ(scheduled_learning_rate(decay.td3(), 300000), 1e-3);
  EXPECT_NEAR(scheduled_learning_rate(decay.td3(), 900000), 1e-4, 1e-15);
  expect_the_paper_but_td3("paper-actor-rate-decay", {"final_learning_rate_fraction", "learning_rate_decay_start_steps",
                                                      "learning_rate_decay_end_steps", "learning_rate_decay_actor_only"});
}

}  // namespace
}  // namespace l2f::learner
