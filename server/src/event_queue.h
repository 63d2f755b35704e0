// Event fan-out to watchers: the per-watcher bounded queue behind
// SessionManager::Watch (the contract is EventQueue in session_manager.h), the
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
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "sltune/server/session_manager.h"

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
    return !shared->wire.empty() && coalesced == shared->event.coalesced() && live == shared->event.live();
  }
  void CopyTo(v1::SessionEvent* out) const;
};

class WatcherQueue final : public EventQueue {
 public:
  static constexpr int kDefaultMaxQueue = 256;
  static constexpr int kMaxMaxQueue = 65536;

  explicit WatcherQueue(int max_queue);

  // Producer side (history replay, tests; live events come through an
  // EventFanout). Never blocks beyond the queue's own mutex; notifies.
  void Push(const v1::SessionEvent& event);
  // The session has ended or was deleted: Done() once drained.
  void Finish();
  bool cancelled() const;

  // Consumer side (EventQueue).
  bool TryPop(v1::SessionEvent* event) override;
  bool Done() const override;
  void SetNotify(std::function<void()> notify) override;
  void Cancel() override;
  // As TryPop, without copying the event: for the streams.
  bool TryPop(WatcherEvent* event);

  // For tests: events waiting now.
  std::size_t size() const;

 private:
  friend class EventFanout;

  // True when an entry was added (coalescing leaves as many to pop as before).
  bool PushLocked(std::shared_ptr<const SharedEvent> shared, bool live, std::int64_t coalesced);
  // From the fan-out: a batch in order, then maybe the end. True: notify.
  bool Append(const std::vector<std::shared_ptr<const SharedEvent>>& events, bool finish);
  bool PopLocal(WatcherEvent* event);
  void Notify();

  const int max_queue_;
  mutable std::mutex mutex_;
  std::deque<WatcherEvent> events_;
  int live_queued_ = 0;
  bool finished_ = false;
  bool cancelled_ = false;
  std::function<void()> notify_;
  std::weak_ptr<EventFanout> source_;  // the fan-out feeding this queue, if any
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
  void Schedule(std::shared_ptr<EventFanout> fanout);
  // Runs what is scheduled, then joins the thread. Idempotent.
  void Stop();

 private:
  void Loop();

  std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<std::shared_ptr<EventFanout>> scheduled_;
  bool stopping_ = false;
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
  void Add(const std::shared_ptr<WatcherQueue>& queue);
  // The session's thread: O(1) whatever the number of watchers. `ends`: the
  // session has ended with this event; its watchers are finished after it.
  void Publish(const v1::SessionEvent& event, bool ends);
  // Hands out what is pending, then finishes every watcher and forgets them.
  void FinishAll();
  // Hands what is pending to the watchers. True when there was something.
  bool Deliver();

 private:
  struct Pending {
    v1::SessionEvent event;
    bool ends = false;
  };
  // With deliver_mutex_ held; returns the queues to notify.
  std::vector<std::shared_ptr<WatcherQueue>> DeliverLocked(bool finish_all);

  FanoutDispatcher* const dispatcher_;
  // Publish <-> Deliver hand-off: held for O(1) work only.
  std::mutex pending_mutex_;
  std::vector<Pending> pending_;
  bool scheduled_ = false;
  std::atomic<bool> has_pending_{false};
  std::atomic<int> watcher_count_{0};
  // One delivery at a time, in order; guards watchers_.
  std::mutex deliver_mutex_;
  std::vector<std::shared_ptr<WatcherQueue>> watchers_;
};

}  // namespace sltune::server
