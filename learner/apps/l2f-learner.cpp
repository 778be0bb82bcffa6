// l2f-learner: trains TD3 on the transitions of any number of actors over DDS and broadcasts the
// policy; checkpoints periodically and on SIGINT/SIGTERM.
#include <CLI/CLI.hpp>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <malloc.h>

#include "l2f/cli.hpp"
#include "l2f/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/learner/checkpoint.hpp"
#include "l2f/learner/dds_learner.hpp"
#include "l2f/learner/service.hpp"
#include "l2f/log.hpp"
#include "l2f/shutdown.hpp"

int main(int argc, char** argv) {
  // Bounded memory once the replay buffer is full. With glibc's defaults the resident size
  // crept up for minutes after that (bench/load.sh, 8 x 8 actors, 100k buffer: 68.6 -> 94.1 MB
  // in 160 s): the mmap threshold rises after each large free, so MB-sized transient buffers
  // (transition samples taken on DDS threads, checkpoint records) stay in per-thread heaps,
  // freed on another thread than the one that allocated them. One heap and a fixed threshold:
  // 65-87 MB, falling back after each checkpoint, over 220 s (figures in the DDS-Security issue
  // notes).
  mallopt(M_ARENA_MAX, 1);
  mallopt(M_MMAP_THRESHOLD, 128 * 1024);
  CLI::App app{"l2f-learner: ingests transitions from any number of actors, trains TD3 at the paper's update ratio "
               "and publishes policies, metrics and checkpoints over DDS"};
  std::string config_path, run_dir, log_level = "info";
  bool resume = false;
  std::uint64_t steps = 0, seed = 0;
  int workers = 2;
  int domain_id = -1;
  app.add_option("--config", config_path, "run configuration (Protobuf text format)")->check(CLI::ExistingFile);
  app.add_option("--run-dir", run_dir, "directory for checkpoints, policy.pb and checkpoint.pb")->required();
  app.add_flag("--resume", resume, "continue from run-dir/checkpoint.pb (or its newest periodic checkpoint)");
  app.add_option("--steps", steps, "environment steps to ingest in total (default: the config's total_steps)");
  app.add_option("--seed", seed, "seed of the networks and minibatch sampling");
  app.add_option("--workers", workers, "update threads")->check(CLI::Range(1, 64));
  app.add_option("--domain-id", domain_id, "DDS domain id (default: the config's service.domain_id)")
      ->check(CLI::Range(0, 232));
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  L2F_CLI_PARSE(app, argc, argv);
  if (!resume && config_path.empty()) {
    std::cerr << "--config is required unless --resume\n";
    return 2;
  }

  l2f::ShutdownSignal shutdown;
  std::atomic<bool> stop{false};
  shutdown.on_request([&stop] { stop = true; });
  try {
    l2f::setup_logging("learner", "0", log_level);
    std::filesystem::create_directories(run_dir);
    l2f::config::RunConfig config;
    std::string checkpoint;
    if (resume) {
      checkpoint = l2f::learner::choose_resume_checkpoint(run_dir);
      // The domain comes from the stored config unless the flag names one.
      config = l2f::learner::read_checkpoint(checkpoint, nullptr).config();
    } else {
      config = l2f::config::load_file(config_path);
    }
    const auto domain = static_cast<dds_domainid_t>(domain_id >= 0 ? domain_id : config.service().domain_id());
    l2f::dds::Participant participant(domain);
    l2f::learner::DdsTransitionSource source(participant);
    l2f::learner::DdsPolicyPublisher publisher(participant);
    l2f::learner::DdsLearnerReporter reporter(participant, config.service().heartbeat_interval_s());
    reporter.process().heartbeat("starting", 0, 0, true);

    std::unique_ptr<l2f::learner::LearnerService> service;
    if (resume) {
      spdlog::info("resuming from {}", checkpoint);
      service = l2f::learner::LearnerService::resume(checkpoint, steps, source, publisher, reporter);
      service->set_run_directory(run_dir);
    } else {
      l2f::learner::LearnerOptions options;
      options.config = config;
      options.seed = seed;
      options.total_steps = steps;
      options.workers = workers;
      options.run_directory = run_dir;
      service = std::make_unique<l2f::learner::LearnerService>(options, source, publisher, reporter);
    }
    const l2f::learner::RunConfigPublisher run_config(participant, service->run_id(), service->config());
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
    reporter.process().heartbeat(finished ? "finished" : "stopped", service->policy_version(),
                                 service->inserted_steps(), true);
    // Actors stop on the "finished" heartbeat; once their writers are gone every DDS entity is
    // deleted normally, and peers see the learner leave at once instead of after its lease.
    const bool no_writers = l2f::learner::drain_until_actors_left(source, publisher, std::chrono::seconds(3));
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
  return 0;
}
