#include "l2f/learner/service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <random>
#include <thread>

#include "l2f/config.hpp"
#include "l2f/file_io.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/policy.hpp"

namespace l2f::learner {

namespace {

// Transition batches taken from the source in one round of the service loop at most, so that
// updates and metrics stay live while a backlog is ingested.
constexpr std::size_t kMaxBatchesPerTake = 16;

// Heartbeats ("checkpointing") from a thread of its own while the service thread takes or writes
// a checkpoint: the final one, with a full replay buffer, is seconds of serialization and fsync,
// longer than the few heartbeat periods after which l2f-monitor (and deploy/train.sh's progress
// line) call a process lost.
class HeartbeatWhileCheckpointing {
 public:
  HeartbeatWhileCheckpointing(LearnerReporter& reporter, double period_s, std::uint64_t policy_version,
                              std::uint64_t step)
      : thread_([this, &reporter, period_s, policy_version, step] {
          std::unique_lock lock(mutex_);
          do reporter.heartbeat("checkpointing", policy_version, step);
          while (!wake_.wait_for(lock, std::chrono::duration<double>(period_s), [this] { return done_; }));
        }) {}
  ~HeartbeatWhileCheckpointing() {
    {
      const std::lock_guard lock(mutex_);
      done_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }
  HeartbeatWhileCheckpointing(const HeartbeatWhileCheckpointing&) = delete;
  HeartbeatWhileCheckpointing& operator=(const HeartbeatWhileCheckpointing&) = delete;

 private:
  std::mutex mutex_;
  std::condition_variable wake_;
  bool done_ = false;
  std::thread thread_;  // last: it starts once the members it waits on exist
};

}  // namespace

std::uint64_t wall_clock_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

BatchValidator::Limits BatchValidator::limits_for(const config::ServiceConfig& service) {
  Limits limits;
  const std::uint64_t per_batch = std::max<std::uint32_t>(service.transitions_per_batch(), 1);
  limits.max_sequence_jump = (std::uint64_t{service.checkpoints_kept()} + 1) * service.checkpoint_interval_steps() /
                                 per_batch +
                             1000;
  limits.writer_silence = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(2 * service.heartbeat_interval_s()));
  return limits;
}

std::optional<std::string> BatchValidator::check(const TransitionBatchHeader& header, std::uint64_t writer) {
  return check(header, writer, Clock::now(), wall_clock_ns());
}

std::optional<std::string> BatchValidator::check(const TransitionBatchHeader& header, std::uint64_t writer,
                                                 Clock::time_point now, std::uint64_t wall_ns,
                                                 std::uint64_t written_ns) {
  if (header.run_id != run_id_) return reject("foreign_run");
  if (header.environment_hash != environment_hash_) return reject("environment_mismatch");
  if (header.actor_incarnation > wall_ns && header.actor_incarnation - wall_ns > limits_.max_clock_ahead_ns)
    return reject("implausible_incarnation");
  // Ingest time: the learner's clock less its pauses between ingest rounds (ingest_round).
  const Clock::time_point ingest_now = now - paused_;
  const auto silence_ns = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(limits_.writer_silence).count());
  auto [it, first] = streams_.try_emplace(header.actor_id, Stream{header.actor_incarnation,
                                                                  header.batch_sequence_number, writer, ingest_now});
  Stream& stream = it->second;
  if (first) stream.last_written_ns = written_ns;
  if (!first) {
    if (writer != stream.writer && stream.writer != 0) {
      // Another DDS writer claims the actor id: a conflict while the stream's writer is live,
      // else a restarted actor process taking its stream over from where it stands.
      const std::uint64_t claimed_ns = written_ns ? std::min(written_ns, wall_ns) : 0;
      if (stream.contender != writer || stream.contender_since == Clock::time_point{}) {
        stream.contender = writer;
        stream.contender_since = ingest_now;
        stream.contender_written_ns = claimed_ns;
        stream.contender_first_sequence = header.batch_sequence_number;
        stream.contender_latest_ns = 0;
      }
      stream.contender_latest_ns = std::max(stream.contender_latest_ns, claimed_ns);
      const bool stamped = stream.contender_written_ns != 0 && stream.last_written_ns != 0;
      const bool writer_live = stamped ? stream.last_written_ns > stream.contender_written_ns
                                       : stream.last_batch > stream.contender_since;
      if (writer_live) {
        // The stream's writer wrote after this one's claim: both are live. The claim starts
        // again with the contender's next batch.
        stream.contender_since = Clock::time_point{};
        return reject("stream_conflict");
      }
      // Only the claim's first batch can take the stream over, so the held batches behind it
      // follow in their order; the silence is of ingest time and, with timestamps, also of
      // write time (the contender wrote that long after the stream's writer last did).
      const bool quiet_long_enough =
          ingest_now - stream.last_batch >= limits_.writer_silence &&
          (!stamped || stream.contender_latest_ns - stream.last_written_ns >= silence_ns);
      if (header.batch_sequence_number != stream.contender_first_sequence || !quiet_long_enough)
        return std::string(kHeld);
      ++actor_restarts_;
      stream = Stream{header.actor_incarnation, header.batch_sequence_number, writer, ingest_now};
    } else {
      if (header.actor_incarnation < stream.incarnation) return reject("stale_incarnation");
      if (header.actor_incarnation > stream.incarnation) {
        // The actor process was restarted: its numbering starts again at 0.
        ++actor_restarts_;
        stream = Stream{header.actor_incarnation, 0, stream.writer, ingest_now};
      }
      if (header.batch_sequence_number < stream.next_sequence) return reject("out_of_order");
      const std::uint64_t jump = header.batch_sequence_number - stream.next_sequence;
      if (jump <= limits_.max_sequence_jump)
        sequence_gaps_ += jump;
      else if (writer == 0)
        return reject("sequence_jump");
      else
        ++sequence_resyncs_;
      stream.writer = writer;
    }
    stream.last_written_ns = written_ns;
  }
  stream.next_sequence = header.batch_sequence_number + 1;
  stream.last_batch = ingest_now;
  return std::nullopt;
}

void BatchValidator::ingest_round(Clock::time_point now) {
  // A pause of ingest (updates, a checkpoint) does not make writers quiet: their batches wait in
  // the reader. Of a gap between rounds, at most half the silence bound counts as ingest time,
  // so a slow learner still decides a takeover within a few rounds.
  const auto counted = limits_.writer_silence / 2;
  if (last_round_ != Clock::time_point{} && now - last_round_ > counted) paused_ += now - last_round_ - counted;
  last_round_ = now;
}

std::vector<std::string> BatchValidator::restore(const std::map<std::uint32_t, Stream>& streams, std::uint64_t gaps,
                                                 std::uint32_t max_actors, std::uint64_t wall_ns) {
  std::vector<std::string> dropped;
  streams_.clear();
  for (const auto& [actor, stream] : streams) {
    const bool ahead = stream.incarnation > wall_ns && stream.incarnation - wall_ns > limits_.max_clock_ahead_ns;
    if (ahead || actor >= max_actors) {
      dropped.push_back("actor " + std::to_string(actor) + " (incarnation " + std::to_string(stream.incarnation) +
                        ", next batch " + std::to_string(stream.next_sequence) + ")");
      continue;
    }
    Stream restored = stream;
    restored.writer = 0;
    restored.last_batch = {};
    streams_[actor] = restored;
  }
  sequence_gaps_ = gaps;
  return dropped;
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
      schedule_(UpdateSchedule::from_config(options.config.td3())),
      limiter_(schedule_.critic(), options.config.service().max_ratio_error_steps()),
      validator_(run_id_, environment_hash_, BatchValidator::limits_for(options.config.service())),
      bounds_(transition_bounds(options.config)) {
  const auto parameters = environment_parameters<float>(config_.environment());
  termination_limits_ = parameters.termination;
  td3_ = std::make_unique<Td3>(config_.td3(), parameters.actor_observation_size(), layout::kCriticObservationSize,
                               seed_, workers_);
  replay_ = std::make_unique<ReplayBuffer>(config_.td3().replay_capacity(), parameters.action_history_length);
  probe_ = std::make_unique<TrainingProbe>(config_.environment());
  next_checkpoint_step_ = config_.service().checkpoint_interval_steps();
  keep_last_good();
}

LearnerService::LearnerService(const checkpoint::CheckpointHeader& header, const std::string& path,
                               std::uint64_t total_steps, TransitionSource& source, PolicyPublisher& publisher,
                               LearnerReporter& reporter, Resumed, std::optional<int> workers)
    : LearnerService(
          [&] {
            LearnerOptions o;
            o.config = header.config();
            o.seed = header.service().seed();
            o.workers = resume_workers(workers, header.service().workers(), path);
            o.run_id = header.service().run_id();
            o.total_steps = total_steps ? total_steps : header.config().total_steps();
            o.run_directory = std::filesystem::path(path).parent_path().string();
            return o;
          }(),
          source, publisher, reporter) {
  restore_td3(header.td3(), *td3_);
  keep_last_good();
  const auto& s = header.service();
  inserted_ = s.inserted_steps();
  policy_version_ = s.policy_version();
  wall_before_s_ = s.wall_s();
  std::map<std::uint32_t, BatchValidator::Stream> streams;
  for (const auto& stream : s.actor_streams())
    streams[stream.actor_id()] = BatchValidator::Stream{stream.incarnation(), stream.next_batch_sequence_number()};
  for (const auto& dropped :
       validator_.restore(streams, s.sequence_gaps(), config_.service().max_actors(), wall_clock_ns()))
    spdlog::warn("checkpoint stream of {} is implausible: not restored (the actor's next batch starts afresh)",
                 dropped);
  actor_updates_at_last_publish_ = actor_updates_at_last_deployed_ = td3_->actor_updates();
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
                                                       LearnerReporter& reporter, std::optional<int> workers) {
  std::unique_ptr<ReplayBuffer> replay;
  const auto header = read_checkpoint(checkpoint_path, [&](const checkpoint::CheckpointHeader& h) -> ReplayBuffer* {
    replay = std::make_unique<ReplayBuffer>(h.config().td3().replay_capacity(),
                                            static_cast<int>(h.config().environment().action_history_length()));
    return replay.get();
  });
  if (!header.has_service())
    throw CheckpointError(checkpoint_path + " is not a checkpoint of l2f-learner (no learner service state)");
  std::unique_ptr<LearnerService> service(
      new LearnerService(header, checkpoint_path, total_steps, source, publisher, reporter, Resumed{}, workers));
  if (replay) service->replay_ = std::move(replay);
  spdlog::info("resumed run {} at {} steps, policy version {}, {} steps in the replay buffer", service->run_id_,
               service->inserted_, service->policy_version_, service->replay_->size());
  return service;
}

LearnerService::~LearnerService() = default;

bool LearnerService::networks_finite() const {
  if (!td3_->actor().parameters().allFinite() || !td3_->actor_target().parameters().allFinite()) return false;
  for (int i = 0; i < 2; ++i)
    if (!td3_->critic(i).parameters().allFinite() || !td3_->critic_target(i).parameters().allFinite()) return false;
  return true;
}

void LearnerService::keep_last_good() { save_td3(*td3_, &last_good_); }

void LearnerService::roll_back(const std::string& why) {
  ++divergences_;
  ++rollbacks_since_good_;
  restore_td3(last_good_, *td3_);
  actor_updates_at_last_publish_ = actor_updates_at_last_deployed_ = td3_->actor_updates();
  if (rollbacks_since_good_ > kMaxRollbacks) {
    halted_ = true;
    spdlog::error("diverged ({}) {} times without a good policy in between: updates stop; the last published policy "
                  "and checkpoint stay the last good ones",
                  why, rollbacks_since_good_);
  } else {
    spdlog::error("diverged ({}): rolled back to the last good state ({} critic / {} actor updates)", why,
                  td3_->critic_updates(), td3_->actor_updates());
  }
  reporter_.heartbeat("diverged", policy_version_, inserted_);
}

policy::PolicySnapshot LearnerService::publish_policy() { return publish(true); }

policy::PolicySnapshot LearnerService::publish(bool with_deployed) {
  if (!networks_finite()) {
    roll_back("non-finite network parameters before publishing");
    policy::PolicySnapshot nothing;
    nothing.set_policy_version(0);
    return nothing;
  }
  keep_last_good();
  rollbacks_since_good_ = 0;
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
  // The Polyak-averaged actor is what consumers get (evaluator, flight stacks), as l2f-train
  // deploys it: it follows the online actor within ~1 / (1 - polyak) actor updates but does not
  // carry the online actor's late-training oscillations. The actors act with the online actor,
  // as TD3 does (Fujimoto et al. 2018, Algorithm 1) and as l2f-train's actor does: acting with
  // the lagging target lost precision and seeds (README, "Why seeds fail").
  auto behaviour = policy::build_snapshot(td3_->actor(), info);
  actor_updates_at_last_publish_ = td3_->actor_updates();
  if (!with_deployed) {
    publisher_.publish(nullptr, behaviour);
    return behaviour;
  }
  auto deployed = policy::build_snapshot(td3_->actor_target(), info);
  publisher_.publish(&deployed, behaviour);
  actor_updates_at_last_deployed_ = td3_->actor_updates();
  return deployed;
}

void LearnerService::ingest(std::vector<IncomingBatch>& batches) {
  validator_.ingest_round(BatchValidator::Clock::now());
  // Held batches first, in the order they arrived (they may be held again).
  if (!held_.empty()) {
    std::deque<IncomingBatch> waiting;
    waiting.swap(held_);
    held_steps_ = 0;
    for (auto& batch : waiting) ingest(batch);
  }
  for (auto& batch : batches) ingest(batch);
}

void LearnerService::ingest(IncomingBatch& batch) {
  // The steps first: a batch whose content is refused leaves the actor's stream as it was.
  if (const auto rejection = check_steps(bounds_, batch.header, batch.steps)) {
    validator_.count_rejection(rejection->reason);
    rejected_steps_ += batch.steps.size();
    rejection_log_.warn(rejection->reason, "transition batch of actor " + std::to_string(batch.header.actor_id) +
                                               " rejected (" + rejection->reason + "): " + rejection->detail);
    return;
  }
  if (auto reason = validator_.check(batch.header, batch.writer, BatchValidator::Clock::now(), wall_clock_ns(),
                                     batch.written_ns)) {
    if (*reason == BatchValidator::kHeld) {
      if (held_steps_ + batch.steps.size() <= kMaxHeldSteps) {
        held_steps_ += batch.steps.size();
        held_.push_back(std::move(batch));
        return;
      }
      reason = "stream_conflict";
      validator_.count_rejection(*reason);
    }
    rejected_steps_ += batch.steps.size();
    rejection_log_.warn(*reason, "transition batch " + std::to_string(batch.header.batch_sequence_number) +
                                     " of actor " + std::to_string(batch.header.actor_id) + " rejected (" + *reason +
                                     ")");
    return;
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
    if (step.terminated) {
      const Termination why = termination_of_critic_observation(termination_limits_, step.next_critic_observation.data());
      ++terminated_by_[static_cast<std::size_t>(why)];
    }
    truncated_ += step.truncated;
  }
}

bool LearnerService::updates_done() const {
  return schedule_.caught_up(inserted_, td3_->critic_updates(), td3_->actor_updates());
}

void LearnerService::report(bool force) {
  const bool warming_up = inserted_ < config_.td3().critic_warmup_steps();
  reporter_.heartbeat(halted_ ? "diverged" : warming_up ? "warmup" : "training", policy_version_, inserted_);
  const double period = config_.service().metrics_interval_s();
  const double dt = seconds_since(last_report_);
  if (!force && dt < period) return;
  const double rate = static_cast<double>(inserted_ - inserted_at_last_report_) / std::max(dt, 1e-9);
  const double after_warmup =
      static_cast<double>(inserted_ > schedule_.critic().warmup_steps() ? inserted_ - schedule_.critic().warmup_steps() : 0);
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
      {"episodes_terminated_unexplained", static_cast<double>(terminated_by_[static_cast<std::size_t>(Termination::kNone)])},
      {"episodes_truncated", static_cast<double>(truncated_)},
      {"policy_version", static_cast<double>(policy_version_)},
      {"policy_lag_versions", policy_lag_count_ ? policy_lag_sum_ / static_cast<double>(policy_lag_count_) : nan},
      {"sequence_gaps", static_cast<double>(validator_.sequence_gaps())},
      {"rejected_steps", static_cast<double>(rejected_steps_)},
      {"divergences", static_cast<double>(divergences_)},
      {"wall_s", wall_before_s_ + seconds_since(started_)},
      {"time_updates_s", time_.updates_s},
      {"time_ingest_s", time_.ingest_s},
      {"time_waiting_s", time_.waiting_s},
      {"time_checkpoints_s", time_.checkpoints_s},
      {"checkpoint_failures", static_cast<double>(checkpoint_failures_)}};
  for (const Termination reason : kTerminationReasons)
    values.emplace_back(std::string("episodes_terminated_") + termination_name(reason),
                        static_cast<double>(terminated_by_[static_cast<std::size_t>(reason)]));
  if (td3_->critic_updates() > 0) {
    const TrainingDiagnostics d = probe_->measure(*td3_, *replay_);
    values.emplace_back("start_q_mean", d.start_q_mean);
    values.emplace_back("start_q_min", d.start_q_min);
    values.emplace_back("actor_saturation", d.actor_saturation);
    values.emplace_back("mean_target_q", td3_->last_critic_stats().mean_target);
  }
  for (const auto& [reason, count] : validator_.rejections())
    values.emplace_back("rejected_batches_" + reason, static_cast<double>(count));
  for (const auto& [actor, stream] : validator_.streams())
    values.emplace_back("batches_from_actor_" + std::to_string(actor), static_cast<double>(stream.next_sequence));
  values.emplace_back("actor_restarts", static_cast<double>(validator_.actor_restarts()));
  values.emplace_back("sequence_resyncs", static_cast<double>(validator_.sequence_resyncs()));
  values.emplace_back("surplus_steps", static_cast<double>(surplus_steps_));
  // Steps the replay buffer refused (order within an episode), by reason.
  for (const auto& [reason, count] : replay_->rejections().as_map())
    if (count > 0) values.emplace_back("rejected_steps_replay_" + reason, static_cast<double>(count));
  for (const auto& [reason, count] : source_.wire_rejections())
    values.emplace_back("rejected_samples_" + reason, static_cast<double>(count));
  reporter_.metrics(inserted_, values);
  spdlog::info("{} / {} steps, {:.0f} steps/s, {} critic / {} actor updates, policy {}, mean episode {:.1f} steps",
               inserted_, total_steps_, rate, td3_->critic_updates(), td3_->actor_updates(), policy_version_,
               episodes_ ? episode_steps_sum_ / static_cast<double>(episodes_) : 0.0);
  last_report_ = std::chrono::steady_clock::now();
  inserted_at_last_report_ = inserted_;
  critic_loss_sum_ = actor_loss_sum_ = policy_lag_sum_ = episode_steps_sum_ = 0;
  critic_loss_count_ = actor_loss_count_ = policy_lag_count_ = episodes_ = truncated_ = 0;
  terminated_by_ = {};
}

bool LearnerService::run(const std::atomic<bool>& stop) {
  started_ = last_report_ = std::chrono::steady_clock::now();
  inserted_at_last_report_ = inserted_;
  // A fresh buffer's pages are cleared on another thread while the actors start and fill the
  // warm-up (about 0.3 s of a core for 1M steps), not on this one before the first policy goes
  // out or, page by page, during ingest. Joined when run() returns.
  const std::jthread populate = populate_pages_in_background(*replay_);
  // Actors act from the first moment: version 1 is the randomly initialized actor (FACTS
  // section 4: warm-up data comes from it), a resumed learner republishes its current one.
  publish_policy();
  const std::uint64_t publish_interval = config_.service().policy_publish_interval_actor_updates();
  const std::uint64_t deployed_interval = config_.service().deployed_policy_publish_interval_actor_updates();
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
    for (int k = 0; k < 32 && !halted_; ++k) {
      // The owed updates, as l2f-train runs them after each step (run_owed_updates).
      const auto round = run_owed_updates(*td3_, *replay_, schedule_, inserted_);
      if (round.critic) {
        const auto& loss = round.critic_stats.loss;
        if (!std::isfinite(loss[0]) || !std::isfinite(loss[1])) {
          roll_back("critic loss " + std::to_string(loss[0]) + ", " + std::to_string(loss[1]));
          break;
        }
        critic_loss_sum_ += 0.5 * (loss[0] + loss[1]);
        ++critic_loss_count_;
      }
      if (round.actor) {
        if (!std::isfinite(round.actor_stats.loss)) {
          roll_back("actor loss " + std::to_string(round.actor_stats.loss));
          break;
        }
        actor_loss_sum_ += round.actor_stats.loss;
        ++actor_loss_count_;
        if (td3_->actor_updates() - actor_updates_at_last_publish_ >= publish_interval)
          publish(td3_->actor_updates() - actor_updates_at_last_deployed_ >= deployed_interval);
      }
      if (!round.any()) break;
      worked = true;
    }
    charge(time_.updates_s);
    if (inserted_ >= total_steps_ && updates_done()) {
      finished = true;
      break;
    }
    const std::uint64_t headroom = limiter_.insert_headroom(inserted_, td3_->critic_updates());
    if (inserted_ < total_steps_ && headroom > 0) {
      // Only the batches the bound leaves room for (at least one, at most 16 a round): taking
      // more would let the inserted steps, made by an older policy, run that many batches past
      // max_ratio_error_steps.
      const std::uint64_t batch_steps = std::max<std::uint64_t>(1, config_.service().transitions_per_batch());
      const auto allowed = static_cast<std::size_t>(std::clamp<std::uint64_t>(
          (headroom + batch_steps - 1) / batch_steps, 1, kMaxBatchesPerTake));
      // Held batches are checked again even when nothing new arrived: the last batches of a
      // writer taking a stream over may be all there is.
      const std::size_t held_before = held_.size();
      if (source_.take(batches, allowed) > 0 || held_before > 0) {
        const bool arrived = !batches.empty();
        ingest(batches);
        worked = arrived || held_.size() < held_before;
      }
    }
    charge(time_.ingest_s);
    if (!worked) {
      source_.wait(std::chrono::milliseconds(20));
      charge(time_.waiting_s);
    }
    report(false);
    // Not at the run's last step: the final checkpoint.pb holds that step once its updates are
    // done, and a periodic one there would be the same 235 MB serialized twice, beside the last
    // updates and then waited for (about 1 s of a 25 s run on 2 cores).
    if (next_checkpoint_step_ && inserted_ >= next_checkpoint_step_ && inserted_ < total_steps_ &&
        !run_directory_.empty()) {
      if (!networks_finite()) roll_back("non-finite network parameters before a checkpoint");
      finish_periodic_checkpoint();
      CheckpointState state;
      {
        const HeartbeatWhileCheckpointing heartbeats(reporter_, config_.service().heartbeat_interval_s(),
                                                     policy_version_, inserted_);
        state = take_checkpoint_state(checkpoint_header(),
                                      config_.service().checkpoint_replay() ? replay_.get() : nullptr);
      }
      // The state is serialized, written, fsynced and renamed while updates go on (a 1M-step
      // buffer is about 235 MB: 0.6 s of serialization and about a second of disk per
      // checkpoint on the test machine, against 0.1 s of copying here).
      checkpoint_writer_.write_periodic(run_directory_ + "/checkpoints", inserted_,
                                        config_.service().checkpoints_kept(), std::move(state));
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
  if (!networks_finite())
    throw CheckpointError("the learner's networks are not finite: " + path + " is not written");
  learner::write_checkpoint(path, checkpoint_header(), config_.service().checkpoint_replay() ? replay_.get() : nullptr);
}

void LearnerService::finish_periodic_checkpoint() {
  try {
    if (const auto path = checkpoint_writer_.wait()) spdlog::info("checkpoint {}", *path);
  } catch (const std::exception& e) {
    // Training goes on: the older periodic checkpoints stay, and the next one tries again.
    ++checkpoint_failures_;
    spdlog::error("periodic checkpoint failed ({} so far): {}", checkpoint_failures_, e.what());
  }
}

void LearnerService::remove_final_policy_marker(const std::string& run_directory) {
  std::error_code ignored;
  std::filesystem::remove(std::filesystem::path(run_directory) / kFinalPolicyMarker, ignored);
}

void LearnerService::write_final_files() {
  if (run_directory_.empty()) return;
  // The periodic checkpoint in flight lands first: the final one is the newest file.
  finish_periodic_checkpoint();
  std::filesystem::create_directories(run_directory_);
  if (!networks_finite()) roll_back("non-finite network parameters at the end of the run");
  const auto snapshot = publish_policy();
  policy::save_snapshot(snapshot, run_directory_ + "/policy.pb");
  // Not fsynced: it only says that the durable policy.pb above is final.
  try {
    write_file_atomically(run_directory_ + "/" + kFinalPolicyMarker,
                          "policy_version " + std::to_string(snapshot.policy_version()) + " training_step " +
                              std::to_string(snapshot.training_step()) + "\n",
                          false);
  } catch (const std::exception& e) {
    spdlog::warn("no final-policy marker ({}): the final evaluation waits for the checkpoint", e.what());
  }
  {
    const HeartbeatWhileCheckpointing heartbeats(reporter_, config_.service().heartbeat_interval_s(), policy_version_,
                                                 inserted_);
    write_checkpoint(run_directory_ + "/checkpoint.pb");
  }
  // The checkpoint knows every version published: a resume continues right above it.
  versions_reserved_ = policy_version_;
  write_policy_version_reservation(run_directory_, run_id_, versions_reserved_);
  spdlog::info("wrote {}/policy.pb (version {}) and checkpoint.pb", run_directory_, snapshot.policy_version());
}

}  // namespace l2f::learner
