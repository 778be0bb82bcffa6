#include "l2f/shutdown.hpp"

#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

namespace l2f {

struct ShutdownSignal::Impl {
  sigset_t set;
  sigset_t previous;
  std::atomic<bool> requested{false};
  std::atomic<int> signal_number{0};
  std::mutex mutex;
  std::vector<std::function<void()>> callbacks;
  std::thread watcher;

  void fire() {
    std::vector<std::function<void()>> run;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (requested.exchange(true)) return;
      run.swap(callbacks);
    }
    for (auto& callback : run) callback();
  }
};

ShutdownSignal::ShutdownSignal() : impl_(new Impl) {
  sigemptyset(&impl_->set);
  sigaddset(&impl_->set, SIGINT);
  sigaddset(&impl_->set, SIGTERM);
  // The watcher inherits SIGINT, SIGTERM and SIGUSR2 blocked; SIGUSR2 (sent only to it, by the
  // destructor) ends it and is unblocked again in this thread afterwards.
  sigset_t with_stop = impl_->set;
  sigaddset(&with_stop, SIGUSR2);
  pthread_sigmask(SIG_BLOCK, &with_stop, &impl_->previous);
  impl_->watcher = std::thread([impl = impl_, with_stop] {
    int number = 0;
    while (sigwait(&with_stop, &number) == 0) {
      if (number == SIGUSR2) return;
      impl->signal_number = number;
      impl->fire();
    }
  });
  sigset_t stop_only;
  sigemptyset(&stop_only);
  sigaddset(&stop_only, SIGUSR2);
  pthread_sigmask(SIG_UNBLOCK, &stop_only, nullptr);
}

ShutdownSignal::~ShutdownSignal() {
  pthread_kill(impl_->watcher.native_handle(), SIGUSR2);
  impl_->watcher.join();
  // Restores the creating thread's mask (the destructor runs where the constructor did).
  pthread_sigmask(SIG_SETMASK, &impl_->previous, nullptr);
  delete impl_;
}

bool ShutdownSignal::requested() const { return impl_->requested.load(); }
int ShutdownSignal::signal_number() const { return impl_->signal_number.load(); }
void ShutdownSignal::request() { impl_->fire(); }

void ShutdownSignal::on_request(std::function<void()> callback) {
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (!impl_->requested) {
      impl_->callbacks.push_back(std::move(callback));
      return;
    }
  }
  callback();
}

}  // namespace l2f
