// A one-way switch that stops waits in progress. A rig opened with one
// (RigOpenOptions::cancellation) gives up waiting for its device or agent
// (connecting, a lease, a capture, a back-off pause, a GenICam camera's
// reconnect) once it is cancelled,
// and from then on fails at once, saying why. The daemon cancels its one at
// shutdown, so that no wait a client started outlives shutdown_timeout_s
// (docs/daemon.md, "Signals and shutdown"). Thread-safe; shared (shared_ptr)
// by whoever cancels and the rigs that watch it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <list>
#include <mutex>
#include <string>
#include <utility>

namespace sltune::devices {

class Cancellation {
 public:
  // Idempotent: the first reason stays. Runs every watch's callback.
  void Cancel(const std::string& reason) {
    std::lock_guard lock(mutex_);
    if (cancelled_) return;
    cancelled_ = true;
    reason_ = reason;
    for (const std::function<void()>* on_cancel : watches_) (*on_cancel)();
    wake_.notify_all();
  }
  bool cancelled() const {
    std::lock_guard lock(mutex_);
    return cancelled_;
  }
  // Why, e.g. "the daemon is shutting down"; "" before Cancel.
  std::string reason() const {
    std::lock_guard lock(mutex_);
    return reason_;
  }
  // Waits `duration`, or less when cancelled meanwhile; false when cancelled.
  bool SleepFor(std::chrono::steady_clock::duration duration) {
    std::unique_lock lock(mutex_);
    return !wake_.wait_for(lock, duration, [this] { return cancelled_; });
  }

  // While it lives, `on_cancel` runs once when the cancellation happens (on
  // the cancelling thread), or here at once when it has happened already.
  // The destructor waits for a callback that is running, so what the
  // callback touches may go right after it. The callback must be quick (it
  // runs under the cancellation's lock) and must not use the Cancellation.
  class Watch {
   public:
    Watch(Cancellation& cancellation, std::function<void()> on_cancel)
        : cancellation_(cancellation), on_cancel_(std::move(on_cancel)) {
      std::lock_guard lock(cancellation_.mutex_);
      if (cancellation_.cancelled_) {
        on_cancel_();
        return;
      }
      position_ = cancellation_.watches_.insert(cancellation_.watches_.end(), &on_cancel_);
      registered_ = true;
    }
    ~Watch() {
      std::lock_guard lock(cancellation_.mutex_);
      if (registered_) cancellation_.watches_.erase(position_);
    }
    Watch(const Watch&) = delete;
    Watch& operator=(const Watch&) = delete;

   private:
    Cancellation& cancellation_;
    std::function<void()> on_cancel_;
    std::list<const std::function<void()>*>::iterator position_;
    bool registered_ = false;
  };

 private:
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool cancelled_ = false;
  std::string reason_;
  std::list<const std::function<void()>*> watches_;
};

}  // namespace sltune::devices
