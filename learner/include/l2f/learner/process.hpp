// The l2f-learner process as a library call: what its command line says, and the run that wires
// the LearnerService (l2f/learner/service.hpp) to DDS (learner/src/dds_process.cpp). This header
// stays free of DDS types, so that the program itself only parses flags.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace l2f::learner {

struct LearnerProcessOptions {
  // The run configuration (Protobuf text format); unused with `resume`, required without it.
  std::string config_path;
  // Checkpoints, policy.pb and checkpoint.pb; created when missing.
  std::string run_directory;
  // Continue from run_directory/checkpoint.pb (or its newest periodic checkpoint).
  bool resume = false;
  // Environment steps to ingest in total; 0: the config's total_steps.
  std::uint64_t total_steps = 0;
  // Seed of the networks and minibatch sampling (a resume keeps the checkpoint's state).
  std::uint64_t seed = 0;
  // Update threads; unset: 2, or with `resume` the stored count. A resume with another count up to
  // the run's td3.update_shares continues bit for bit (the bits depend on the shares only).
  std::optional<int> workers;
  // The DDS domain; unset: the config's service.domain_id (with `resume`, the stored config's).
  std::optional<std::uint32_t> domain_id;
  std::string log_level = "info";
};

// Runs the learner until its step target or SIGINT/SIGTERM, then writes the final checkpoint and
// policy and leaves DDS; returns the exit status (0, or 1 after a runtime failure, logged). Call
// it from main before any thread starts: it installs the shutdown signal handling
// (l2f/shutdown.hpp) and the allocator's settings, both process-wide.
int run_learner_process(const LearnerProcessOptions& options);

}  // namespace l2f::learner
