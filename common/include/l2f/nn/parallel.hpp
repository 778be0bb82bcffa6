// A fixed team of threads for data-parallel network updates. run(task, shares) calls task(w) once
// for every share w in [0, shares) and returns when all are done; shares may be more or fewer
// than the threads. Shares are claimed from a counter by whichever thread is free, the caller
// included: a share's result depends only on w, so the outcome is the same whichever thread ran
// it, and on a loaded machine the caller simply runs the shares a descheduled helper has not
// claimed (never slower than one thread). Threads spin briefly before sleeping on a futex
// (std::atomic::wait): the tasks are short (a fraction of a millisecond) and come in quick
// succession.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace l2f::nn {

class WorkerTeam {
 public:
  // threads >= 1: the caller plus threads - 1 helpers; throws std::invalid_argument.
  explicit WorkerTeam(int threads);
  ~WorkerTeam();
  WorkerTeam(const WorkerTeam&) = delete;
  WorkerTeam& operator=(const WorkerTeam&) = delete;

  // The threads, the caller included.
  int size() const { return threads_count_; }
  // Runs task(w) for every share w in [0, shares) (shares >= 0); rethrows the first exception a
  // share threw. Not reentrant.
  void run(const std::function<void(int share)>& task, int shares);
  // One share per thread.
  void run(const std::function<void(int share)>& task) { run(task, threads_count_); }

 private:
  // Claims and runs shares of the current round until none is left.
  void run_shares();
  void helper_loop();

  int threads_count_;
  std::vector<std::thread> threads_;
  std::atomic<const std::function<void(int)>*> task_{nullptr};
  std::atomic<std::uint64_t> generation_{0};
  // The open round: its share count in the high 32 bits, the next share to claim in the low.
  std::atomic<std::uint64_t> next_share_{0};
  std::atomic<int> done_shares_{0};
  std::atomic<bool> stop_{false};
  std::mutex error_mutex_;
  std::exception_ptr error_;
};

}  // namespace l2f::nn
