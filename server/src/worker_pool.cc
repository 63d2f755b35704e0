// A fixed set of threads running posted tasks in order (worker_pool.h).
#include "worker_pool.h"

#include <pthread.h>

#include <utility>

#include "sltune/core/float_environment.h"

namespace sltune::server {

WorkerPool::WorkerPool(int threads, std::string name) : WorkerPool(threads, std::move(name), 0) {}

WorkerPool::WorkerPool(int threads, std::string name, std::size_t max_queued)
    : max_queued_(max_queued) {
  threads_.reserve(static_cast<std::size_t>(threads));
  for (int i = 0; i < threads; ++i) {
    threads_.emplace_back([this] { Loop(); });
    // Named so that top -H and gdb show which pool is busy (15 characters at most).
    const std::string thread_name = (name + "-" + std::to_string(i)).substr(0, 15);
    pthread_setname_np(threads_.back().native_handle(), thread_name.c_str());
  }
}

WorkerPool::~WorkerPool() { Stop(); }

void WorkerPool::Post(std::function<void()> task) {
  (void)Enqueue(std::move(task), /*bounded=*/false);
}

bool WorkerPool::TryPost(std::function<void()> task) {
  return Enqueue(std::move(task), /*bounded=*/true);
}

bool WorkerPool::Enqueue(std::function<void()> task, bool bounded) {
  {
    MutexLock lock(mutex_);
    if (!stopping_) {
      if (bounded && max_queued_ > 0 && tasks_.size() >= max_queued_) return false;
      tasks_.push_back(std::move(task));
      wake_.NotifyOne();
      return true;
    }
  }
  task();
  return true;
}

void WorkerPool::Stop() {
  {
    MutexLock lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  wake_.NotifyAll();
  for (auto& thread : threads_) thread.join();
}

void WorkerPool::Loop() {
  core::FlushDenormals();  // decode and evaluation requests compute here
  for (;;) {
    std::function<void()> task;
    {
      MutexLock lock(mutex_);
      wake_.Wait(lock, [this]() SLTUNE_REQUIRES(mutex_) { return stopping_ || !tasks_.empty(); });
      if (tasks_.empty()) return;  // stopping, and nothing left to run
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    task();
  }
}

}  // namespace sltune::server
