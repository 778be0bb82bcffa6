// A fixed team of threads for data-parallel network updates. run(task) calls task(w) once for
// every share w in [0, size()) and returns when all are done. Shares are claimed from a counter
// by whichever thread is free, the caller included: a share's result depends only on w, so the
// outcome is the same whichever thread ran it, and on a loaded machine the caller simply runs
// the shares a descheduled helper has not claimed (never slower than one thread). Threads spin
// briefly before sleeping on a futex (std::atomic::wait): the tasks are short (a fraction of a
// millisecond) and come in quick succession.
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
  // shares >= 1: the caller plus shares - 1 helper threads; throws std::invalid_argument.
  explicit WorkerTeam(int shares);
  ~WorkerTeam();
  WorkerTeam(const WorkerTeam&) = delete;
  WorkerTeam& operator=(const WorkerTeam&) = delete;

  int size() const { return shares_; }
  // Runs task(w) for every share w; rethrows the first exception a share threw. Not reentrant.
  void run(const std::function<void(int share)>& task);

 private:
  // Claims and runs shares of the current round until none is left.
  void run_shares();
  void helper_loop();

  int shares_;
  std::vector<std::thread> threads_;
  std::atomic<const std::function<void(int)>*> task_{nullptr};
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> next_share_{0};
  std::atomic<int> done_shares_{0};
  std::atomic<bool> stop_{false};
  std::mutex error_mutex_;
  std::exception_ptr error_;
};

}  // namespace l2f::nn
