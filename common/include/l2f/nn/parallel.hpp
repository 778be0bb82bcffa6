// A fixed team of worker threads for data-parallel network updates: run(task) calls task(w) for
// every worker w at once and returns when all are done. The caller is worker 0, so a team of
// two uses one extra thread. Workers spin briefly before sleeping on a futex (std::atomic::wait),
// because the tasks are short (a fraction of a millisecond) and come in quick succession.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <thread>
#include <vector>

namespace l2f::nn {

class WorkerTeam {
 public:
  // workers >= 1; throws std::invalid_argument otherwise.
  explicit WorkerTeam(int workers);
  ~WorkerTeam();
  WorkerTeam(const WorkerTeam&) = delete;
  WorkerTeam& operator=(const WorkerTeam&) = delete;

  int size() const { return workers_; }
  // Runs task(0) on the calling thread and task(1..size-1) on the team; rethrows the first
  // exception a worker threw. Not reentrant.
  void run(const std::function<void(int worker)>& task);

 private:
  void worker_loop(int worker);

  int workers_;
  std::vector<std::thread> threads_;
  const std::function<void(int)>* task_ = nullptr;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<bool> stop_{false};
  std::exception_ptr error_;
  std::atomic<bool> has_error_{false};
};

}  // namespace l2f::nn
