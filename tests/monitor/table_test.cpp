// The monitor's table: rows from heartbeats and metrics, lost processes, last evaluation.
#include "l2f/monitor/table.hpp"

#include <gtest/gtest.h>

namespace l2f::monitor {
namespace {

Heartbeat heartbeat(const std::string& role, const std::string& id, std::uint64_t step) {
  Heartbeat s;
  s.role = role;
  s.id = id;
  s.state = "running";
  s.step = step;
  s.policy_version = 4;
  s.heartbeat_period_s = 0.5;
  s.host = "localhost";
  return s;
}

TEST(ProcessTable, OrdersRowsAndMarksSilentProcessesLost) {
  ProcessTable table(3);
  table.on_heartbeat(heartbeat("actor", "10", 5), 100.0);
  table.on_heartbeat(heartbeat("actor", "2", 7), 100.0);
  table.on_heartbeat(heartbeat("learner", "0", 9), 100.0);
  table.on_heartbeat(heartbeat("evaluator", "0", 1), 100.0);
  auto rows = table.rows();
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0].role, "learner");
  EXPECT_EQ(rows[1].id, "2") << "numeric ids in numeric order";
  EXPECT_EQ(rows[2].id, "10");
  EXPECT_EQ(rows[3].role, "evaluator");

  EXPECT_TRUE(table.refresh(101.4).empty()) << "1.4 s < 3 periods of 0.5 s";
  table.on_heartbeat(heartbeat("learner", "0", 10), 101.4);
  const auto lost = table.refresh(101.6);
  ASSERT_EQ(lost.size(), 3u) << "every process but the learner missed 3 heartbeats";
  EXPECT_TRUE(table.refresh(101.7).empty()) << "a lost process is reported once";
  for (const auto& row : table.rows()) EXPECT_EQ(row.lost, row.role != "learner") << row.role << " " << row.id;
  EXPECT_NE(table.render(101.7).find("LOST"), std::string::npos);
  // A heartbeat brings it back.
  table.on_heartbeat(heartbeat("actor", "2", 8), 102.0);
  for (const auto& row : table.rows()) {
    if (row.role == "actor" && row.id == "2") {
      EXPECT_FALSE(row.lost);
    }
  }
}

TEST(ProcessTable, KeepsNewestMetricsAndLastEvaluation) {
  ProcessTable table;
  MetricsSample m;
  m.source_role = "learner";
  m.source_id = "0";
  m.values = {{"transitions_per_s", 1234.0}, {"critic_loss", 0.5}};
  table.on_metrics(m, 10);
  m.values = {{"transitions_per_s", 2000.0}};
  table.on_metrics(m, 11);
  MetricsSample e;
  e.source_role = "evaluator";
  e.source_id = "0";
  e.training_step = 50000;
  e.values = {{"survival_rate", 0.75}, {"final_position_error_m", std::nan("")}};
  table.on_metrics(e, 12);
  const auto rows = table.rows();
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(rows[0].metrics.at("transitions_per_s"), 2000.0);
  EXPECT_DOUBLE_EQ(rows[0].metrics.at("critic_loss"), 0.5) << "older values stay until replaced";
  EXPECT_DOUBLE_EQ(table.last_evaluation().at("survival_rate"), 0.75);
  EXPECT_EQ(table.last_evaluation_step(), 50000u);
  const auto j = table.to_json(12);
  EXPECT_TRUE(j["last_evaluation"]["final_position_error_m"].is_null()) << "NaN must become null in JSON";
  EXPECT_EQ(j["processes"].size(), 2u);
  EXPECT_NE(table.render(12).find("survival 0.75"), std::string::npos) << table.render(12);
  EXPECT_EQ(table.render(12).find("best so far"), std::string::npos) << "no kept policy was reported";
  e.values = {{"survival_rate", 0.5}, {"best_policy_version", 41.0}, {"best_survival_rate", 0.97}};
  table.on_metrics(e, 13);
  EXPECT_NE(table.render(13).find("best so far: version 41, survival 0.97"), std::string::npos) << table.render(13);
}

// The service's progress line comes from what the learner and the evaluator published.
TEST(ServiceProgress, FromLearnerMetricsAndTheNewestEvaluation) {
  ProcessTable table;
  EXPECT_EQ(service_progress(table).state, "waiting for the learner");
  auto learner = heartbeat("learner", "0", 200'000);
  learner.state = "training";
  learner.policy_version = 17;
  table.on_heartbeat(learner, 1);
  MetricsSample m;
  m.source_role = "learner";
  m.source_id = "0";
  m.training_step = 200'000;
  m.values = {{"steps_ingested", 200'000.0}, {"total_steps", 1'000'000.0}, {"transitions_per_s", 4000.0},
              {"wall_s", 50.0}};
  table.on_metrics(m, 1);
  MetricsSample e;
  e.source_role = "evaluator";
  e.source_id = "0";
  e.values = {{"survival_rate", 0.75}};
  table.on_metrics(e, 1);
  const learner::Progress p = service_progress(table);
  EXPECT_EQ(p.state, "training");
  EXPECT_EQ(p.step, 200'000u);
  EXPECT_EQ(p.total_steps, 1'000'000u);
  EXPECT_DOUBLE_EQ(p.steps_per_s, 4000.0);
  EXPECT_DOUBLE_EQ(p.elapsed_s, 50.0);
  EXPECT_DOUBLE_EQ(p.policy_version, 17.0);
  EXPECT_DOUBLE_EQ(p.validation_survival_rate, 0.75);
  EXPECT_NE(learner::format_progress(p).find("ETA 3:20"), std::string::npos) << learner::format_progress(p);
}

// A learner metrics sample becomes a curve record with the keys l2f-train writes.
TEST(ServiceCurve, LearnerMetricsMapOntoTheCurveSchema) {
  ProcessTable table;
  MetricsSample e;
  e.source_role = "evaluator";
  e.source_id = "0";
  e.values = {{"survival_rate", 0.5}};
  table.on_metrics(e, 1);
  MetricsSample m;
  m.source_role = "learner";
  m.source_id = "0";
  m.training_step = 30'000;
  m.values = {{"steps_ingested", 30'000.0}, {"wall_s", 12.5},       {"transitions_per_s", 2400.0},
              {"episodes", 7.0},            {"mean_episode_steps", 88.0}, {"critic_updates", 1500.0},
              {"actor_updates", 1.0},       {"critic_loss", 0.25},  {"actor_loss", std::nan("")},
              {"policy_version", 3.0},      {"start_q_mean", 41.5},  {"start_q_min", 12.25},
              {"actor_saturation", 0.125},  {"mean_target_q", 38.0},
              {"episodes_terminated_position", 4.0}, {"episodes_terminated_position_error_integral", 2.0},
              {"episodes_truncated", 1.0}};
  table.on_metrics(m, 2);
  const learner::CurveRecord r = curve_record(m, table);
  EXPECT_EQ(r.step, 30'000u);
  EXPECT_DOUBLE_EQ(r.wall_s, 12.5);
  EXPECT_DOUBLE_EQ(r.transitions_per_s, 2400.0);
  EXPECT_EQ(r.episodes, 7u);
  EXPECT_DOUBLE_EQ(r.mean_episode_steps, 88.0);
  EXPECT_EQ(r.critic_updates, 1500u);
  EXPECT_EQ(r.actor_updates, 1u);
  EXPECT_DOUBLE_EQ(r.critic_loss, 0.25);
  EXPECT_TRUE(std::isnan(r.actor_loss));
  EXPECT_DOUBLE_EQ(r.policy_version, 3.0);
  EXPECT_DOUBLE_EQ(r.validation_survival_rate, 0.5);
  EXPECT_DOUBLE_EQ(r.start_q_mean, 41.5);
  EXPECT_DOUBLE_EQ(r.start_q_min, 12.25);
  EXPECT_DOUBLE_EQ(r.actor_saturation, 0.125);
  EXPECT_DOUBLE_EQ(r.mean_target_q, 38.0);
  EXPECT_DOUBLE_EQ(r.episodes_terminated_position, 4.0);
  EXPECT_DOUBLE_EQ(r.episodes_terminated_position_error_integral, 2.0);
  EXPECT_DOUBLE_EQ(r.episodes_truncated, 1.0);
  EXPECT_TRUE(std::isnan(r.episodes_terminated_linear_velocity)) << "a count the learner did not report";
}

}  // namespace
}  // namespace l2f::monitor
