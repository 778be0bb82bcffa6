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

// Waiting: spin (the other thread runs on another core and answers within microseconds), then
// yield (on a loaded machine it may need this core), then sleep on the futex (long gaps such
// as the warm-up or a checkpoint).
constexpr auto kSpin = std::chrono::microseconds(30);
constexpr auto kYield = std::chrono::microseconds(300);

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

WorkerTeam::WorkerTeam(int threads) : threads_count_(threads) {
  if (threads < 1) throw std::invalid_argument("WorkerTeam: threads < 1");
  // A round of no shares: nothing to claim until the first run().
  next_share_.store(0);
  for (int t = 1; t < threads; ++t) threads_.emplace_back([this] { helper_loop(); });
}

WorkerTeam::~WorkerTeam() {
  stop_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_acq_rel);
  generation_.notify_all();
  for (auto& t : threads_) t.join();
}

void WorkerTeam::run_shares() {
  for (;;) {
    // The round's share count travels with the index, so a claim that lands after the round
    // ended (a helper late from its last share) compares against the round it belongs to.
    const std::uint64_t claim = next_share_.fetch_add(1, std::memory_order_acq_rel);
    const int w = static_cast<int>(claim & 0xffffffffu), shares = static_cast<int>(claim >> 32);
    if (w >= shares) return;
    const auto* task = task_.load(std::memory_order_acquire);
    try {
      (*task)(w);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(error_mutex_);
      if (!error_) error_ = std::current_exception();
    }
    if (done_shares_.fetch_add(1, std::memory_order_acq_rel) + 1 == shares) done_shares_.notify_all();
  }
}

void WorkerTeam::run(const std::function<void(int)>& task, int shares) {
  if (shares < 0) throw std::invalid_argument("WorkerTeam::run: shares < 0");
  task_.store(&task, std::memory_order_release);
  done_shares_.store(0, std::memory_order_release);
  // Opening the shares last publishes the task to every thread that claims one.
  next_share_.store(static_cast<std::uint64_t>(shares) << 32, std::memory_order_release);
  if (!threads_.empty()) {
    generation_.fetch_add(1, std::memory_order_acq_rel);
    generation_.notify_all();
  }
  run_shares();
  wait_until([this, shares] { return done_shares_.load(std::memory_order_acquire) == shares; },
             [this, shares] {
               const int now = done_shares_.load(std::memory_order_acquire);
               if (now != shares) done_shares_.wait(now, std::memory_order_acquire);
             });
  std::exception_ptr error;
  {
    const std::lock_guard<std::mutex> lock(error_mutex_);
    error = error_;
    error_ = nullptr;
  }
  if (error) std::rethrow_exception(error);
}

void WorkerTeam::helper_loop() {
  std::uint64_t seen = 0;
  while (true) {
    wait_until([&] { return generation_.load(std::memory_order_acquire) != seen; },
               [&] { generation_.wait(seen, std::memory_order_acquire); });
    seen = generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    run_shares();
  }
}

}  // namespace l2f::nn
