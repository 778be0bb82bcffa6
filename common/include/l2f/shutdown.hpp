// Orderly shutdown on SIGINT/SIGTERM for every l2f process.
//
// The signals are blocked in every thread and received by one watcher thread with sigwait(),
// so the reaction (setting the flag, waking DDS waitsets through a guard condition, ...) runs
// in ordinary thread context instead of a signal handler.
#pragma once

#include <functional>

namespace l2f {

class ShutdownSignal {
 public:
  // Must be created in main() before any other thread starts (threads inherit the mask).
  ShutdownSignal();
  ~ShutdownSignal();
  ShutdownSignal(const ShutdownSignal&) = delete;
  ShutdownSignal& operator=(const ShutdownSignal&) = delete;

  // True once SIGINT or SIGTERM arrived (or request() was called).
  bool requested() const;
  // The signal number received (0 if none or requested programmatically).
  int signal_number() const;
  // Requests shutdown from the program itself (e.g. the step target is reached).
  void request();
  // Called once, from the watcher thread (or request()'s caller), when shutdown is requested.
  void on_request(std::function<void()> callback);

 private:
  struct Impl;
  Impl* impl_;
};

}  // namespace l2f
