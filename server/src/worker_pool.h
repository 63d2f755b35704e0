// A fixed set of threads running posted tasks in order: the Tuner service's
// pools (tuner_service.h says which calls run where). Its threads flush
// denormals (float_environment.h): decode and evaluation requests compute here.
#pragma once

#include <cstddef>
#include <deque>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "thread_annotations.h"

namespace sltune::server {

// A fixed set of threads running posted tasks in order.
class WorkerPool {
 public:
  WorkerPool(int threads, std::string name);
  ~WorkerPool();  // Stop()
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // `max_queued`: tasks that may wait for a thread (TryPost); 0 = no bound.
  WorkerPool(int threads, std::string name, std::size_t max_queued);
  // Runs `task` on a pool thread; after Stop(), on the caller's thread (a
  // posted task often finishes an RPC, so it must never be dropped).
  void Post(std::function<void()> task) SLTUNE_EXCLUDES(mutex_);
  // As Post, but false (and `task` not run) when max_queued tasks wait already.
  bool TryPost(std::function<void()> task) SLTUNE_EXCLUDES(mutex_);
  // Runs the tasks already posted, then joins the threads. Idempotent.
  void Stop() SLTUNE_EXCLUDES(mutex_);

 private:
  void Loop() SLTUNE_EXCLUDES(mutex_);
  // Post's and TryPost's one path: queued, refused when `bounded` and full, or
  // run here after Stop().
  bool Enqueue(std::function<void()> task, bool bounded) SLTUNE_EXCLUDES(mutex_);

  Mutex mutex_;
  CondVar wake_;
  std::deque<std::function<void()>> tasks_ SLTUNE_GUARDED_BY(mutex_);
  std::size_t max_queued_ = 0;  // set once, at construction
  bool stopping_ SLTUNE_GUARDED_BY(mutex_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace sltune::server
