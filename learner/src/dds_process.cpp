// The l2f-learner process (l2f/learner/process.hpp): the DDS participant and adapters around one
// LearnerService, the run configuration on the wire, resume, shutdown and the end of the run.
#include "l2f/learner/process.hpp"

#include <malloc.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include "l2f/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/dds_learner.hpp"
#include "l2f/learner/service.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

namespace l2f::learner {

int run_learner_process(const LearnerProcessOptions& options) {
  // Bounded memory once the replay buffer is full. With glibc's defaults the resident size
  // crept up for minutes after that (bench/load.sh, 8 x 8 actors, 100k buffer: 68.6 -> 94.1 MB
  // in 160 s): the mmap threshold rises after each large free, so MB-sized transient buffers
  // (transition samples taken on DDS threads, checkpoint records) stay in per-thread heaps,
  // freed on another thread than the one that allocated them. One heap and a fixed threshold:
  // 65-87 MB, falling back after each checkpoint, over 220 s (figures in the DDS-Security issue
  // notes). Up to 8 MB free at the heap's top stays mapped (the default trims above 128 kB):
  // each 16 kB transition sample Cyclone allocates in dds_take otherwise landed on pages just
  // given back, about 13,000 page faults in a paper run, and ingest took 0.53 s instead of 0.40
  // (perf record -e page-faults; README, performance section).
  mallopt(M_ARENA_MAX, 1);
  mallopt(M_MMAP_THRESHOLD, 128 * 1024);
  mallopt(M_TRIM_THRESHOLD, 8 * 1024 * 1024);
  ShutdownSignal shutdown;
  std::atomic<bool> stop{false};
  shutdown.on_request([&stop] { stop = true; });
  try {
    setup_logging("learner", "0", options.log_level);
    std::filesystem::create_directories(options.run_directory);
    LearnerService::remove_final_policy_marker(options.run_directory);
    config::RunConfig config;
    std::string checkpoint;
    if (options.resume) {
      checkpoint = choose_resume_checkpoint(options.run_directory);
      // The domain comes from the stored config unless the options name one.
      config = read_checkpoint(checkpoint, nullptr).config();
    } else {
      config = config::load_file(options.config_path);
    }
    const auto domain = static_cast<dds_domainid_t>(options.domain_id.value_or(config.service().domain_id()));
    dds::Participant participant(domain);
    DdsTransitionSource source(participant, config.service().transitions_per_batch(),
                               config.service().transition_steps_in_flight());
    DdsPolicyPublisher publisher(participant);
    DdsLearnerReporter reporter(participant, config.service().heartbeat_interval_s());
    reporter.process().heartbeat("starting", 0, 0, true);

    std::unique_ptr<LearnerService> service;
    if (options.resume) {
      spdlog::info("resuming from {}", checkpoint);
      service = LearnerService::resume(checkpoint, options.total_steps, source, publisher, reporter, options.workers);
      service->set_run_directory(options.run_directory);
    } else {
      LearnerOptions learner;
      learner.config = config;
      learner.seed = options.seed;
      learner.total_steps = options.total_steps;
      learner.workers = options.workers.value_or(2);
      learner.run_directory = options.run_directory;
      service = std::make_unique<LearnerService>(learner, source, publisher, reporter);
    }
    const RunConfigPublisher run_config(participant, service->run_id(), service->config());
    spdlog::info("run {} on DDS domain {}: waiting for actors", service->run_id(), domain);
    const bool finished = service->run(stop);
    reporter.process().heartbeat("stopping", service->policy_version(), service->inserted_steps(), true);
    service->write_final_files();
    spdlog::info("{} at {} steps (policy version {}, {} sequence gaps, {} rejected steps)",
                 finished ? "finished" : "stopped", service->inserted_steps(), service->policy_version(),
                 service->validator().sequence_gaps(), service->rejected_steps());
    const auto& t = service->time_shares();
    spdlog::info("time: {:.1f} s updates, {:.1f} s ingest, {:.1f} s waiting for data, {:.1f} s checkpoints",
                 t.updates_s, t.ingest_s, t.waiting_s, t.checkpoints_s);
    log_process_resources();
    reporter.process().heartbeat(finished ? "finished" : "stopped", service->policy_version(),
                                 service->inserted_steps(), true);
    // Actors stop on the "finished" heartbeat; once their writers are gone every DDS entity is
    // deleted normally, and peers see the learner leave at once instead of after its lease.
    const bool no_writers = drain_until_actors_left(source, publisher, std::chrono::seconds(3));
    if (no_writers) {
      spdlog::info("no actor left: leaving DDS");
      return 0;
    }
    // Writers still sending (actors not stopped): Cyclone DDS 0.10.2 cannot delete a reader
    // whose KEEP_ALL history is full while matched writers keep sending (its receive thread
    // retries the delivery with the reader pinned, and dds_delete waits for it forever).
    // Everything is written and acknowledged by now, so the process ends without tearing down
    // its DDS entities; peers see it leave through its lease.
    spdlog::warn("{} transition writers still matched: exiting without DDS teardown",
                 source.reader().matched_writers());
    spdlog::shutdown();
    std::fflush(nullptr);
    std::_Exit(0);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}

}  // namespace l2f::learner
