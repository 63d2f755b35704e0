// Event fan-out to watchers: the per-watcher bounded queue behind
// SessionManager::Watch (WatcherQueue, which Watch returns), the
// per-session fan-out that feeds those queues, and the thread that runs it.
//
// Cost on the session's thread. Emit hands one event to the session's
// EventFanout (Publish: one short lock, at most one wake-up of the fan-out
// thread) and returns; nothing it does grows with the number of watchers.
// The fan-out thread serializes the event once (SharedEvent::wire), appends
// one shared pointer to it to every watcher's queue and notifies each queue
// once per batch of events, so the streams write the same bytes without a
// copy or a serialization of their own. A queue that finds itself empty asks
// its fan-out for what it has not handed out yet (Deliver), so whatever the
// session emitted before a TryPop is visible to it whether or not the fan-out
// thread has run yet.
//
// Bound. Only live events count against max_queue: the history a watcher asks
// for is queued in full ahead of them (it is already in memory, and coalescing
// it would defeat asking for it). When max_queue live events are waiting, a
// new live iteration event replaces the newest queued live iteration event:
// that one is removed and the new one appended (so the order of events is kept)
// with the removed one's `coalesced` count plus one. When none of the waiting
// events is an iteration, the new one is queued beyond the bound and the next
// ones coalesce into it, so a stalled watcher holds at most one iteration event
// more than max_queue events, and the newest iteration always reaches it.
// State, metrics, checkpoint and warning events are always queued.
//
// Rate. A queue with a minimum iteration interval (WatchSessionRequest's
// max_iteration_rate_hz) takes at most one live iteration event per interval.
// One that comes sooner replaces the live iteration event still queued, if
// any, or else is held; later ones coalesce into the held one, which is queued
// when its interval is over (the fan-out thread wakes for it: FanoutDispatcher
// ::WakeAt), or just before the next other event, or at Finish, whichever
// comes first. So a watcher sees the newest iteration at most one interval
// late, never an event out of order, and a fast session costs it a bounded
// number of writes per second.
//
// Lock order (clang checks the GUARDED_BY/REQUIRES of thread_annotations.h):
// a session's events_mutex (Publish, Add) -> EventFanout::deliver_mutex_ ->
// EventFanout::pending_mutex_, WatcherQueue::mutex_, FanoutDispatcher::mutex_.
// A queue's notify runs with none of these held.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "sltune/server/session_manager.h"
#include "thread_annotations.h"

namespace sltune::server {

class EventFanout;

// One event as the session emitted it, and its serialized bytes (empty when
// it was not serialized: history replays and tests).
struct SharedEvent {
  v1::SessionEvent event;
  std::string wire;
};

// What a watcher pops: the shared event and the two fields that are the
// watcher's own.
struct WatcherEvent {
  std::shared_ptr<const SharedEvent> shared;
  std::int64_t coalesced = 0;
  bool live = true;

  // The shared bytes are this watcher's event exactly.
  bool wire_is_exact() const {
    return !shared->wire.empty() && coalesced == shared->event.coalesced() &&
           live == shared->event.live();
  }
  void CopyTo(v1::SessionEvent* out) const;
};

// One watcher's bounded event queue. The session pushes (never blocks); the
// stream pops. When the queue is full, an iteration event replaces the newest
// queued iteration event and bumps its `coalesced` count instead of growing the
// queue; other events are always queued.
class WatcherQueue final {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr int kDefaultMaxQueue = 256;
  static constexpr int kMaxMaxQueue = 65536;
  // WatchSessionRequest.max_iteration_rate_hz: unset, and its range when set (0 = no limit).
  static constexpr double kDefaultMaxIterationRateHz = 10;
  static constexpr double kMinMaxIterationRateHz = 0.1;
  static constexpr double kMaxMaxIterationRateHz = 1000;

  // `min_iteration_interval` zero: every live iteration is queued (up to the
  // bound). `clock`: for tests; steady_clock by default.
  explicit WatcherQueue(int max_queue,
                        Clock::duration min_iteration_interval = Clock::duration::zero(),
                        std::function<Clock::time_point()> clock = {});

  // Producer side (history replay, tests; live events come through an
  // EventFanout). Never blocks beyond the queue's own mutex; notifies.
  void Push(const v1::SessionEvent& event);
  // The session has ended or was deleted: Done() once drained.
  void Finish();
  bool cancelled() const;

  // Consumer side (the stream).
  // Next event, or false when none is queued right now.
  bool TryPop(v1::SessionEvent* event);
  // True when the session has ended (FINISHED, STOPPED, FAILED, deleted) and
  // every event has been popped: the stream can finish.
  bool Done() const;
  // Called (on the session's thread, so it must not block) whenever an event
  // is queued or the queue becomes Done. Set before the first TryPop.
  void SetNotify(std::function<void()> notify);
  // The watcher has gone: the session drops this queue.
  void Cancel();
  // As TryPop, without copying the event: for the streams.
  bool TryPop(WatcherEvent* event);

  // For tests: events waiting now (a held iteration is not counted), and
  // whether an iteration is held back by the rate.
  std::size_t size() const;
  bool holding() const;

  // The dispatcher's timer: queues the held iteration if its time has come
  // (then notifies). Returns when to try again if one is still held early.
  std::optional<Clock::time_point> ReleaseHeld();

 private:
  friend class EventFanout;

  // What handing events to the queue did.
  struct Added {
    bool notify = false;                    // an entry was added (coalescing adds none)
    std::optional<Clock::time_point> hold;  // an iteration is held until then
  };
  Added PushLocked(std::shared_ptr<const SharedEvent> shared, bool live, std::int64_t coalesced)
      SLTUNE_REQUIRES(mutex_);
  // The bound's part of PushLocked. True when an entry was added.
  bool QueueLocked(std::shared_ptr<const SharedEvent> shared, bool live, std::int64_t coalesced)
      SLTUNE_REQUIRES(mutex_);
  // Replaces the newest queued live iteration event; false when there is none.
  bool ReplaceNewestIterationLocked(std::shared_ptr<const SharedEvent>& shared,
                                    std::int64_t coalesced) SLTUNE_REQUIRES(mutex_);
  // Queues the held iteration, if any. True when an entry was added.
  bool FlushHeldLocked() SLTUNE_REQUIRES(mutex_);
  // From the fan-out: a batch in order, then maybe the end.
  Added Append(const std::vector<std::shared_ptr<const SharedEvent>>& events, bool finish)
      SLTUNE_EXCLUDES(mutex_);
  bool PopLocal(WatcherEvent* event) SLTUNE_EXCLUDES(mutex_);
  void Notify() SLTUNE_EXCLUDES(mutex_);

  const int max_queue_;
  const Clock::duration min_iteration_interval_;
  const std::function<Clock::time_point()> clock_;
  mutable Mutex mutex_;
  std::deque<WatcherEvent> events_ SLTUNE_GUARDED_BY(mutex_);
  int live_queued_ SLTUNE_GUARDED_BY(mutex_) = 0;
  std::optional<WatcherEvent> held_
      SLTUNE_GUARDED_BY(mutex_);  // a live iteration waiting for its interval
  Clock::time_point held_until_ SLTUNE_GUARDED_BY(mutex_) = {};
  // When the last live iteration was queued.
  std::optional<Clock::time_point> last_iteration_ SLTUNE_GUARDED_BY(mutex_);
  bool finished_ SLTUNE_GUARDED_BY(mutex_) = false;
  bool cancelled_ SLTUNE_GUARDED_BY(mutex_) = false;
  std::function<void()> notify_ SLTUNE_GUARDED_BY(mutex_);
  std::weak_ptr<EventFanout> source_
      SLTUNE_GUARDED_BY(mutex_);  // the fan-out feeding this queue, if any
};

// The thread that runs the fan-outs (one per SessionManager): sessions'
// threads only schedule work on it.
class FanoutDispatcher {
 public:
  FanoutDispatcher();
  ~FanoutDispatcher();  // Stop()
  FanoutDispatcher(const FanoutDispatcher&) = delete;
  FanoutDispatcher& operator=(const FanoutDispatcher&) = delete;

  // Runs fanout->Deliver() on the fan-out thread; after Stop(), at once.
  void Schedule(std::shared_ptr<EventFanout> fanout) SLTUNE_EXCLUDES(mutex_);
  // Runs queue->ReleaseHeld() on the fan-out thread at `when` (if the queue
  // still exists then); after Stop(), never (FinishAll flushes held events).
  void WakeAt(WatcherQueue::Clock::time_point when, std::weak_ptr<WatcherQueue> queue)
      SLTUNE_EXCLUDES(mutex_);
  // Runs what is scheduled, then joins the thread. Idempotent.
  void Stop() SLTUNE_EXCLUDES(mutex_);

 private:
  struct Timer {
    WatcherQueue::Clock::time_point when;
    std::weak_ptr<WatcherQueue> queue;
    bool operator>(const Timer& other) const { return when > other.when; }
  };
  void Loop() SLTUNE_EXCLUDES(mutex_);

  Mutex mutex_;
  CondVar wake_;
  std::vector<std::shared_ptr<EventFanout>> scheduled_ SLTUNE_GUARDED_BY(mutex_);
  std::vector<Timer> timers_ SLTUNE_GUARDED_BY(mutex_);  // a min-heap on `when`
  bool stopping_ SLTUNE_GUARDED_BY(mutex_) = false;
  std::thread thread_;
};

// One session's watchers. Publish is called with the session's event lock
// held (it orders events); so is Add, which is what keeps an event from
// reaching a new watcher both from history and live.
class EventFanout : public std::enable_shared_from_this<EventFanout> {
 public:
  // `dispatcher` must outlive the fan-out's use; null: deliver on Publish's thread.
  explicit EventFanout(FanoutDispatcher* dispatcher);

  // Hands what is pending to the current watchers, then adds `queue`: it gets
  // the events published from now on.
  void Add(const std::shared_ptr<WatcherQueue>& queue) SLTUNE_EXCLUDES(deliver_mutex_);
  // The session's thread: O(1) whatever the number of watchers. `ends`: the
  // session has ended with this event; its watchers are finished after it.
  void Publish(const v1::SessionEvent& event, bool ends) SLTUNE_EXCLUDES(pending_mutex_);
  // Hands out what is pending, then finishes every watcher and forgets them.
  void FinishAll() SLTUNE_EXCLUDES(deliver_mutex_);
  // Hands what is pending to the watchers. True when there was something.
  bool Deliver() SLTUNE_EXCLUDES(deliver_mutex_);

 private:
  struct Pending {
    v1::SessionEvent event;
    bool ends = false;
  };
  // With deliver_mutex_ held; returns the queues to notify.
  std::vector<std::shared_ptr<WatcherQueue>> DeliverLocked(bool finish_all)
      SLTUNE_REQUIRES(deliver_mutex_);

  FanoutDispatcher* const dispatcher_;
  // Publish <-> Deliver hand-off: held for O(1) work only.
  Mutex pending_mutex_;
  std::vector<Pending> pending_ SLTUNE_GUARDED_BY(pending_mutex_);
  bool scheduled_ SLTUNE_GUARDED_BY(pending_mutex_) = false;
  std::atomic<bool> has_pending_{false};
  std::atomic<int> watcher_count_{0};
  // One delivery at a time, in order; guards watchers_.
  Mutex deliver_mutex_;
  std::vector<std::shared_ptr<WatcherQueue>> watchers_ SLTUNE_GUARDED_BY(deliver_mutex_);
};

}  // namespace sltune::server
