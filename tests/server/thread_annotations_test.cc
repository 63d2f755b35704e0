// The annotated mutex, its scoped lock and condition variable
// (server/src/thread_annotations.h): they lock, unlock and wait as the std
// types they wrap.
#include "thread_annotations.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace sltune::server {
namespace {

using namespace std::chrono_literals;

struct Guarded {
  Mutex mutex;
  CondVar changed;
  int value SLTUNE_GUARDED_BY(mutex) = 0;
};

TEST(MutexLock, KeepsOtherThreadsOutUntilItsScopeEnds) {
  Guarded guarded;
  std::atomic<bool> entered{false};
  std::thread other;
  {
    MutexLock lock(guarded.mutex);
    other = std::thread([&] {
      MutexLock other_lock(guarded.mutex);
      guarded.value = 2;
      entered = true;
    });
    std::this_thread::sleep_for(50ms);
    EXPECT_FALSE(entered.load());  // blocked on the mutex we hold
    guarded.value = 1;
  }
  other.join();
  EXPECT_TRUE(entered.load());
  MutexLock lock(guarded.mutex);
  EXPECT_EQ(guarded.value, 2);  // it ran after our scope, not before
}

TEST(MutexLock, UnlockLetsOthersInAndLockTakesItBack) {
  Guarded guarded;
  MutexLock lock(guarded.mutex);
  guarded.value = 1;
  lock.Unlock();
  std::thread other([&] {
    MutexLock other_lock(guarded.mutex);
    guarded.value = 2;
  });
  other.join();  // would never end if Unlock had not let go
  lock.Lock();
  EXPECT_EQ(guarded.value, 2);
}

TEST(CondVar, WaitReturnsOnceThePredicateHolds) {
  Guarded guarded;
  std::thread setter([&] {
    std::this_thread::sleep_for(20ms);
    {
      MutexLock lock(guarded.mutex);
      guarded.value = 7;
    }
    guarded.changed.NotifyAll();
  });
  {
    MutexLock lock(guarded.mutex);
    guarded.changed.Wait(lock, [&]() SLTUNE_REQUIRES(guarded.mutex) { return guarded.value == 7; });
    EXPECT_EQ(guarded.value, 7);
  }
  setter.join();
}

TEST(CondVar, WaitUntilGivesUpAtTheDeadline) {
  Guarded guarded;
  MutexLock lock(guarded.mutex);
  const auto start = std::chrono::steady_clock::now();
  const bool done = guarded.changed.WaitUntil(
      lock, start + 30ms, [&]() SLTUNE_REQUIRES(guarded.mutex) { return guarded.value == 1; });
  EXPECT_FALSE(done);
  EXPECT_GE(std::chrono::steady_clock::now() - start, 30ms);
  guarded.value = 1;
  EXPECT_TRUE(guarded.changed.WaitUntil(
      lock, start, [&]() SLTUNE_REQUIRES(guarded.mutex) { return guarded.value == 1; }));
}

}  // namespace
}  // namespace sltune::server
