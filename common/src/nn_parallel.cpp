// Worker team of common/include/l2f/nn/parallel.hpp.
#include "l2f/nn/parallel.hpp"

#include <chrono>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace l2f::nn {
namespace {

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

// Waiting for a worker: spin (the partner is running on another core and answers within
// microseconds), then yield (on a loaded machine the partner may need this core), then sleep on
// the futex (long gaps: warm-up, checkpoints).
constexpr auto kSpin = std::chrono::microseconds(30);
constexpr auto kYield = std::chrono::microseconds(300);

// Waits until done() holds, then returns; `sleep` blocks until the watched value changes.
template <typename Done, typename Sleep>
void wait_until(Done done, Sleep sleep) {
  if (done()) return;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0;; ++i) {
    if (done()) return;
    if ((i & 63) == 63) {
      const auto waited = std::chrono::steady_clock::now() - start;
      if (waited > kYield) break;
      if (waited > kSpin) std::this_thread::yield();
    }
    cpu_relax();
  }
  while (!done()) sleep();
}

}  // namespace

WorkerTeam::WorkerTeam(int workers) : workers_(workers) {
  if (workers < 1) throw std::invalid_argument("WorkerTeam: workers < 1");
  for (int w = 1; w < workers; ++w) threads_.emplace_back([this, w] { worker_loop(w); });
}

WorkerTeam::~WorkerTeam() {
  stop_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_acq_rel);
  generation_.notify_all();
  for (auto& t : threads_) t.join();
}

void WorkerTeam::run(const std::function<void(int)>& task) {
  if (workers_ == 1) {
    task(0);
    return;
  }
  task_ = &task;
  pending_.store(workers_ - 1, std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_acq_rel);
  generation_.notify_all();
  std::exception_ptr own_error;
  try {
    task(0);
  } catch (...) {
    own_error = std::current_exception();
  }
  wait_until([this] { return pending_.load(std::memory_order_acquire) == 0; },
             [this] {
               const int now = pending_.load(std::memory_order_acquire);
               if (now != 0) pending_.wait(now, std::memory_order_acquire);
             });
  task_ = nullptr;
  if (own_error) std::rethrow_exception(own_error);
  if (has_error_.exchange(false)) {
    auto e = error_;
    error_ = nullptr;
    std::rethrow_exception(e);
  }
}

void WorkerTeam::worker_loop(int worker) {
  std::uint64_t seen = 0;
  while (true) {
    wait_until([&] { return generation_.load(std::memory_order_acquire) != seen; },
               [&] { generation_.wait(seen, std::memory_order_acquire); });
    seen = generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    try {
      (*task_)(worker);
    } catch (...) {
      // Only the first error is kept; the others are the same failure seen by other workers.
      bool expected = false;
      if (has_error_.compare_exchange_strong(expected, true)) error_ = std::current_exception();
    }
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) pending_.notify_all();
  }
}

}  // namespace l2f::nn
