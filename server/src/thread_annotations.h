// Clang's thread-safety analysis for the daemon's locks (the shape of
// libcamera's base/thread_annotations.h and base/mutex.h): the attributes,
// and a mutex, its scoped lock and a condition variable that carry them, so
// that a clang build (-Wthread-safety is an error there: the top
// CMakeLists.txt) refuses guarded state read or written without its lock, and
// a *Locked function called without it. Other compilers see the attributes as
// nothing and the classes as the std types they wrap: the same behaviour.
//
// Why a wrapper: libstdc++'s std::mutex, lock_guard and unique_lock carry no
// attributes, so the analysis cannot see them lock anything.
//
// A condition's predicate is a lambda, which the analysis checks as a function
// of its own: mark it SLTUNE_REQUIRES(the mutex) (CondVar calls it locked).
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <utility>

#if defined(__clang__)
#define SLTUNE_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define SLTUNE_THREAD_ANNOTATION(x)
#endif

#define SLTUNE_CAPABILITY(name) SLTUNE_THREAD_ANNOTATION(capability(name))
#define SLTUNE_SCOPED_CAPABILITY SLTUNE_THREAD_ANNOTATION(scoped_lockable)
#define SLTUNE_GUARDED_BY(mutex) SLTUNE_THREAD_ANNOTATION(guarded_by(mutex))
#define SLTUNE_REQUIRES(...) SLTUNE_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
#define SLTUNE_EXCLUDES(...) SLTUNE_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
#define SLTUNE_ACQUIRE(...) SLTUNE_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
#define SLTUNE_RELEASE(...) SLTUNE_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
#define SLTUNE_RETURN_CAPABILITY(x) SLTUNE_THREAD_ANNOTATION(lock_returned(x))

namespace sltune::server {

// A std::mutex the analysis knows as a capability.
class SLTUNE_CAPABILITY("mutex") Mutex {
 public:
  Mutex() = default;
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;

  void lock() SLTUNE_ACQUIRE() { mutex_.lock(); }
  void unlock() SLTUNE_RELEASE() { mutex_.unlock(); }

 private:
  friend class MutexLock;
  std::mutex mutex_;
};

// Holds a Mutex for its scope (std::unique_lock inside); Unlock and Lock let
// go of it and take it again in the middle, and a CondVar wait lets go of it
// while it waits.
class SLTUNE_SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex& mutex) SLTUNE_ACQUIRE(mutex) : lock_(mutex.mutex_) {}
  ~MutexLock() SLTUNE_RELEASE() {}
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

  void Unlock() SLTUNE_RELEASE() { lock_.unlock(); }
  void Lock() SLTUNE_ACQUIRE() { lock_.lock(); }

 private:
  friend class CondVar;
  std::unique_lock<std::mutex> lock_;
};

// A std::condition_variable waited on through a MutexLock.
class CondVar {
 public:
  // Waits until `done()` (called with the lock held) returns true.
  template <typename Predicate>
  void Wait(MutexLock& lock, Predicate done) {
    wake_.wait(lock.lock_, std::move(done));
  }
  // As Wait, until `deadline` at most; false when `done()` is still false.
  template <typename Clock, typename Duration, typename Predicate>
  bool WaitUntil(MutexLock& lock, const std::chrono::time_point<Clock, Duration>& deadline,
                 Predicate done) {
    return wake_.wait_until(lock.lock_, deadline, std::move(done));
  }
  void NotifyOne() { wake_.notify_one(); }
  void NotifyAll() { wake_.notify_all(); }

 private:
  std::condition_variable wake_;
};

}  // namespace sltune::server
