#include "l2f/learner/service.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "l2f/config.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/policy.hpp"

namespace l2f::learner {

std::optional<std::string> BatchValidator::check(const idl::TransitionBatchHeader& header) {
  auto reject = [&](const std::string& reason) -> std::optional<std::string> {
    ++rejections_[reason];
    return reason;
  };
  if (header.run_id != run_id_) return reject("foreign_run");
  if (header.environment_hash != environment_hash_) return reject("environment_mismatch");
  auto [it, first] = streams_.try_emplace(header.actor_id,
                                          Stream{header.actor_incarnation, header.batch_sequence_number});
  Stream& stream = it->second;
  if (!first) {
    if (header.actor_incarnation < stream.incarnation) return reject("stale_incarnation");
    if (header.actor_incarnation > stream.incarnation) {
      // The actor process was restarted: its numbering starts again at 0.
      ++actor_restarts_;
      stream = Stream{header.actor_incarnation, 0};
    }
    if (header.batch_sequence_number < stream.next_sequence) return reject("out_of_order");
    sequence_gaps_ += header.batch_sequence_number - stream.next_sequence;
  }
  stream.next_sequence = header.batch_sequence_number + 1;
  return std::nullopt;
}

namespace {

std::string new_run_id(std::uint64_t seed) {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::gmtime(&t));
  std::random_device device;
  char suffix[16];
  std::snprintf(suffix, sizeof suffix, "%06x", device() & 0xFFFFFFu);
  return std::string(stamp) + "-s" + std::to_string(seed) + "-" + suffix;
}

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

LearnerService::LearnerService(const LearnerOptions& options, TransitionSource& source, PolicyPublisher& publisher,
                               LearnerReporter& reporter)
    : config_(options.config),
      seed_(options.seed),
      workers_(options.workers),
      run_id_(options.run_id.empty() ? new_run_id(options.seed) : options.run_id),
      run_directory_(options.run_directory),
      environment_hash_(config::environment_hash(options.config.environment())),
      total_steps_(options.total_steps ? options.total_steps : options.config.total_steps()),
      source_(source),
      publisher_(publisher),
      reporter_(reporter),
      critic_schedule_{options.config.td3().critic_warmup_steps(), options.config.td3().critic_update_interval_steps()},
      actor_schedule_{options.config.td3().actor_warmup_steps(), options.config.td3().actor_update_interval_steps()},
      limiter_(critic_schedule_, options.config.service().max_ratio_error_steps()),
      validator_(run_id_, environment_hash_) {
  const auto parameters = environment_parameters<float>(config_.environment());
  td3_ = std::make_unique<Td3>(config_.td3(), parameters.actor_observation_size(), layout::kCriticObservationSize,
                               seed_, workers_);
  replay_ = std::make_unique<ReplayBuffer>(config_.td3().replay_capacity(), parameters.action_history_length);
  next_checkpoint_step_ = config_.service().checkpoint_interval_steps();
}

LearnerService::LearnerService(const checkpoint::CheckpointHeader& header, const std::string& path,
                               std::uint64_t total_steps, TransitionSource& source, PolicyPublisher& publisher,
                               LearnerReporter& reporter, Resumed)
    : LearnerService(
          [&] {
            LearnerOptions o;
            o.config = header.config();
            o.seed = header.service().seed();
            o.workers = static_cast<int>(header.service().workers());
            o.run_id = header.service().run_id();
            o.total_steps = total_steps ? total_steps : header.config().total_steps();
            o.run_directory = std::filesystem::path(path).parent_path().string();
            return o;
          }(),
          source, publisher, reporter) {
  restore_td3(header.td3(), *td3_);
  const auto& s = header.service();
  inserted_ = s.inserted_steps();
  policy_version_ = s.policy_version();
  wall_before_s_ = s.wall_s();
  std::map<std::uint32_t, BatchValidator::Stream> streams;
  for (const auto& stream : s.actor_streams())
    streams[stream.actor_id()] = BatchValidator::Stream{stream.incarnation(), stream.next_batch_sequence_number()};
  validator_.restore(streams, s.sequence_gaps());
  actor_updates_at_last_publish_ = td3_->actor_updates();
  const std::uint64_t interval = config_.service().checkpoint_interval_steps();
  next_checkpoint_step_ = interval ? (inserted_ / interval + 1) * interval : 0;
  resumed_ = true;
  continue_above_reserved_versions();
}

void LearnerService::set_run_directory(const std::string& directory) {
  run_directory_ = directory;
  if (resumed_) continue_above_reserved_versions();
}

void LearnerService::continue_above_reserved_versions() {
  if (run_directory_.empty()) return;
  const auto reserved = read_policy_version_reservation(run_directory_, run_id_);
  if (!reserved || *reserved <= policy_version_) return;
  spdlog::warn("versions up to {} may have been published after the checkpoint (version {}): continuing above them",
               *reserved, policy_version_);
  policy_version_ = *reserved;
  versions_reserved_ = *reserved;
}

std::unique_ptr<LearnerService> LearnerService::resume(const std::string& checkpoint_path, std::uint64_t total_steps,
                                                       TransitionSource& source, PolicyPublisher& publisher,
                                                       LearnerReporter& reporter) {
  std::unique_ptr<ReplayBuffer> replay;
  const auto header = read_checkpoint(checkpoint_path, [&](const checkpoint::CheckpointHeader& h) -> ReplayBuffer* {
    replay = std::make_unique<ReplayBuffer>(h.config().td3().replay_capacity(),
                                            static_cast<int>(h.config().environment().action_history_length()));
    return replay.get();
  });
  if (!header.has_service())
    throw CheckpointError(checkpoint_path + " is not a checkpoint of l2f-learner (no learner service state)");
  std::unique_ptr<LearnerService> service(
      new LearnerService(header, checkpoint_path, total_steps, source, publisher, reporter, Resumed{}));
  if (replay) service->replay_ = std::move(replay);
  spdlog::info("resumed run {} at {} steps, policy version {}, {} steps in the replay buffer", service->run_id_,
               service->inserted_, service->policy_version_, service->replay_->size());
  return service;
}

LearnerService::~LearnerService() = default;

policy::PolicySnapshot LearnerService::publish_policy() {
  policy::SnapshotInfo info;
  info.run_id = run_id_;
  info.policy_version = ++policy_version_;
  if (!run_directory_.empty() && policy_version_ > versions_reserved_) {
    versions_reserved_ = policy_version_ + kPolicyVersionBlock - 1;
    std::filesystem::create_directories(run_directory_);
    write_policy_version_reservation(run_directory_, run_id_, versions_reserved_);
  }
  info.training_step = inserted_;
  info.environment_hash = environment_hash_;
  info.hover_throttle = environment_parameters<double>(config_.environment()).dynamics.hover_throttle();
  info.action_history_length = config_.environment().action_history_length();
  // The Polyak-averaged actor is what every consumer gets (actors, evaluator, flight stacks), as
  // l2f-train deploys it: it follows the online actor within ~1 / (1 - polyak) actor updates
  // but does not carry the online actor's late-training oscillations. TD3 is off-policy, so
  // acting with it changes only how far the data lags the online actor.
  auto snapshot = policy::build_snapshot(td3_->actor_target(), info);
  publisher_.publish(snapshot);
  actor_updates_at_last_publish_ = td3_->actor_updates();
  return snapshot;
}

void LearnerService::ingest(std::vector<IncomingBatch>& batches) {
  for (auto& batch : batches) {
    if (validator_.check(batch.header)) {
      rejected_steps_ += batch.steps.size();
      continue;
    }
    policy_lag_sum_ += static_cast<double>(policy_version_ - std::min(policy_version_, batch.header.policy_version));
    ++policy_lag_count_;
    for (const auto& step : batch.steps) {
      // The step target is exact: what arrives past it is not trained on.
      if (inserted_ >= total_steps_) {
        ++surplus_steps_;
        continue;
      }
      if (!replay_->add(step)) {
        ++rejected_steps_;
        continue;
      }
      ++inserted_;
      if (step.terminated || step.truncated) {
        ++episodes_;
        episode_steps_sum_ += step.step_in_episode + 1.0;
      }
    }
  }
}

bool LearnerService::updates_done() const {
  return td3_->critic_updates() >= critic_schedule_.due(inserted_) &&
         td3_->actor_updates() >= actor_schedule_.due(inserted_);
}

void LearnerService::report(bool force) {
  const bool warming_up = inserted_ < config_.td3().critic_warmup_steps();
  reporter_.heartbeat(warming_up ? "warmup" : "training", policy_version_, inserted_);
  const double period = config_.service().metrics_interval_s();
  const double dt = seconds_since(last_report_);
  if (!force && dt < period) return;
  const double rate = static_cast<double>(inserted_ - inserted_at_last_report_) / std::max(dt, 1e-9);
  const double after_warmup =
      static_cast<double>(inserted_ > critic_schedule_.warmup_steps ? inserted_ - critic_schedule_.warmup_steps : 0);
  const auto nan = std::nan("");
  std::vector<std::pair<std::string, double>> values{
      {"steps_ingested", static_cast<double>(inserted_)},
      {"total_steps", static_cast<double>(total_steps_)},
      {"transitions_per_s", rate},
      {"critic_updates", static_cast<double>(td3_->critic_updates())},
      {"actor_updates", static_cast<double>(td3_->actor_updates())},
      {"critic_updates_per_step", after_warmup > 0 ? static_cast<double>(td3_->critic_updates()) / after_warmup : nan},
      {"update_backlog", static_cast<double>(limiter_.backlog(inserted_, td3_->critic_updates()))},
      {"replay_size", static_cast<double>(replay_->size())},
      {"critic_loss", critic_loss_count_ ? critic_loss_sum_ / static_cast<double>(critic_loss_count_) : nan},
      {"actor_loss", actor_loss_count_ ? actor_loss_sum_ / static_cast<double>(actor_loss_count_) : nan},
      {"mean_episode_steps", episodes_ ? episode_steps_sum_ / static_cast<double>(episodes_) : nan},
      {"episodes", static_cast<double>(episodes_)},
      {"policy_version", static_cast<double>(policy_version_)},
      {"policy_lag_versions", policy_lag_count_ ? policy_lag_sum_ / static_cast<double>(policy_lag_count_) : nan},
      {"sequence_gaps", static_cast<double>(validator_.sequence_gaps())},
      {"rejected_steps", static_cast<double>(rejected_steps_)},
      {"wall_s", wall_before_s_ + seconds_since(started_)},
      {"time_updates_s", time_.updates_s},
      {"time_ingest_s", time_.ingest_s},
      {"time_waiting_s", time_.waiting_s},
      {"time_checkpoints_s", time_.checkpoints_s}};
  for (const auto& [reason, count] : validator_.rejections())
    values.emplace_back("rejected_batches_" + reason, static_cast<double>(count));
  for (const auto& [actor, stream] : validator_.streams())
    values.emplace_back("batches_from_actor_" + std::to_string(actor), static_cast<double>(stream.next_sequence));
  values.emplace_back("actor_restarts", static_cast<double>(validator_.actor_restarts()));
  values.emplace_back("surplus_steps", static_cast<double>(surplus_steps_));
  for (const auto& [reason, count] : source_.wire_rejections())
    values.emplace_back("rejected_samples_" + reason, static_cast<double>(count));
  reporter_.metrics(inserted_, values);
  spdlog::info("{} / {} steps, {:.0f} steps/s, {} critic / {} actor updates, policy {}, mean episode {:.1f} steps",
               inserted_, total_steps_, rate, td3_->critic_updates(), td3_->actor_updates(), policy_version_,
               episodes_ ? episode_steps_sum_ / static_cast<double>(episodes_) : 0.0);
  last_report_ = std::chrono::steady_clock::now();
  inserted_at_last_report_ = inserted_;
  critic_loss_sum_ = actor_loss_sum_ = policy_lag_sum_ = episode_steps_sum_ = 0;
  critic_loss_count_ = actor_loss_count_ = policy_lag_count_ = episodes_ = 0;
}

bool LearnerService::run(const std::atomic<bool>& stop) {
  started_ = last_report_ = std::chrono::steady_clock::now();
  inserted_at_last_report_ = inserted_;
  // Actors act from the first moment: version 1 is the randomly initialized actor (FACTS
  // section 4: warm-up data comes from it), a resumed learner republishes its current one.
  publish_policy();
  const std::uint64_t publish_interval = config_.service().policy_publish_interval_actor_updates();
  std::vector<IncomingBatch> batches;
  bool finished = false;
  using Clock = std::chrono::steady_clock;
  auto lap = Clock::now();
  // Adds the time since the last lap to `share` (one clock read per phase, not per update).
  auto charge = [&lap](double& share) {
    const auto now = Clock::now();
    share += std::chrono::duration<double>(now - lap).count();
    lap = now;
  };
  while (!stop) {
    bool worked = false;
    // Due updates first, a bounded number per round so that ingest and metrics stay live.
    for (int k = 0; k < 32 && replay_->sampleable() > 0; ++k) {
      bool updated = false, critic_updated = false;
      if (limiter_.can_update(inserted_, td3_->critic_updates())) {
        const auto stats = td3_->update_critic(*replay_);
        critic_loss_sum_ += 0.5 * (stats.loss[0] + stats.loss[1]);
        ++critic_loss_count_;
        updated = critic_updated = true;
      }
      if (td3_->actor_updates() < actor_schedule_.due(inserted_)) {
        // As l2f-train: the delayed actor update reuses the critic update's minibatch
        // (Fujimoto et al.'s TD3), which also trained better than a fresh batch there.
        const auto stats = critic_updated && td3_->actor_may_reuse_critic_batch() ? td3_->update_actor_on_critic_batch()
                                                                                  : td3_->update_actor(*replay_);
        actor_loss_sum_ += stats.loss;
        ++actor_loss_count_;
        updated = true;
        if (td3_->actor_updates() - actor_updates_at_last_publish_ >= publish_interval) publish_policy();
      }
      if (!updated) break;
      worked = true;
    }
    charge(time_.updates_s);
    if (inserted_ >= total_steps_ && updates_done()) {
      finished = true;
      break;
    }
    if (inserted_ < total_steps_ && limiter_.can_insert(inserted_, td3_->critic_updates())) {
      if (source_.take(batches, 16) > 0) {
        ingest(batches);
        worked = true;
      }
    }
    charge(time_.ingest_s);
    if (!worked) {
      source_.wait(std::chrono::milliseconds(20));
      charge(time_.waiting_s);
    }
    report(false);
    if (next_checkpoint_step_ && inserted_ >= next_checkpoint_step_ && !run_directory_.empty()) {
      const auto path = write_periodic_checkpoint(run_directory_ + "/checkpoints", inserted_,
                                                  config_.service().checkpoints_kept(), checkpoint_header(),
                                                  config_.service().checkpoint_replay() ? replay_.get() : nullptr);
      spdlog::info("checkpoint {}", path);
      next_checkpoint_step_ += config_.service().checkpoint_interval_steps();
      charge(time_.checkpoints_s);
    }
  }
  report(true);
  return finished;
}

checkpoint::CheckpointHeader LearnerService::checkpoint_header() const {
  checkpoint::CheckpointHeader header;
  header.set_format_version(kCheckpointFormatVersion);
  *header.mutable_config() = config_;
  header.mutable_config()->set_total_steps(total_steps_);
  save_td3(*td3_, header.mutable_td3());
  auto* s = header.mutable_service();
  s->set_run_id(run_id_);
  s->set_seed(seed_);
  s->set_workers(static_cast<std::uint32_t>(workers_));
  s->set_inserted_steps(inserted_);
  s->set_policy_version(policy_version_);
  for (const auto& [actor, stream] : validator_.streams()) {
    auto* stored = s->add_actor_streams();
    stored->set_actor_id(actor);
    stored->set_incarnation(stream.incarnation);
    stored->set_next_batch_sequence_number(stream.next_sequence);
  }
  s->set_sequence_gaps(validator_.sequence_gaps());
  s->set_wall_s(wall_before_s_ + seconds_since(started_));
  return header;
}

void LearnerService::write_checkpoint(const std::string& path) const {
  learner::write_checkpoint(path, checkpoint_header(), config_.service().checkpoint_replay() ? replay_.get() : nullptr);
}

void LearnerService::write_final_files() {
  if (run_directory_.empty()) return;
  std::filesystem::create_directories(run_directory_);
  const auto snapshot = publish_policy();
  policy::save_snapshot(snapshot, run_directory_ + "/policy.pb");
  write_checkpoint(run_directory_ + "/checkpoint.pb");
  // The checkpoint knows every version published: a resume continues right above it.
  versions_reserved_ = policy_version_;
  write_policy_version_reservation(run_directory_, run_id_, versions_reserved_);
  spdlog::info("wrote {}/policy.pb (version {}) and checkpoint.pb", run_directory_, snapshot.policy_version());
}

}  // namespace l2f::learner
