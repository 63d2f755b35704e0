#include "event_queue.h"

#include <pthread.h>

#include <algorithm>
#include <functional>
#include <iterator>
#include <utility>

namespace sltune::server {

void WatcherEvent::CopyTo(v1::SessionEvent* out) const {
  *out = shared->event;
  out->set_coalesced(coalesced);
  out->set_live(live);
}

// ---- WatcherQueue ---------------------------------------------------------------

WatcherQueue::WatcherQueue(int max_queue, Clock::duration min_iteration_interval,
                           std::function<Clock::time_point()> clock)
    : max_queue_(max_queue),
      min_iteration_interval_(min_iteration_interval),
      clock_(clock ? std::move(clock) : [] { return Clock::now(); }) {}

void WatcherQueue::Push(const v1::SessionEvent& event) {
  auto shared = std::make_shared<SharedEvent>();
  shared->event = event;
  {
    MutexLock lock(mutex_);
    if (cancelled_ || finished_) return;
    // A hold made here is released by TryPop once due (no dispatcher to wake).
    if (!PushLocked(std::move(shared), event.live(), event.coalesced()).notify) return;
  }
  Notify();
}

WatcherQueue::Added WatcherQueue::PushLocked(std::shared_ptr<const SharedEvent> shared, bool live,
                                             std::int64_t coalesced) {
  Added added;
  const bool rated =
      live && shared->event.has_iteration() && min_iteration_interval_ > Clock::duration::zero();
  if (!rated) {
    // Another event is never delayed: a held iteration goes first, so the order is kept.
    added.notify = FlushHeldLocked();
    added.notify |= QueueLocked(std::move(shared), live, coalesced);
    return added;
  }
  if (held_) {  // the newest replaces the held one and inherits its count
    held_->coalesced += 1 + coalesced;
    held_->shared = std::move(shared);
    return added;
  }
  const Clock::time_point now = clock_();
  if (last_iteration_ && now - *last_iteration_ < min_iteration_interval_) {
    // Too soon: replace the iteration still waiting to be written, else hold this one.
    if (ReplaceNewestIterationLocked(shared, coalesced)) return added;
    held_ = WatcherEvent{std::move(shared), coalesced, true};
    held_until_ = *last_iteration_ + min_iteration_interval_;
    added.hold = held_until_;
    return added;
  }
  last_iteration_ = now;
  added.notify = QueueLocked(std::move(shared), live, coalesced);
  return added;
}

bool WatcherQueue::ReplaceNewestIterationLocked(std::shared_ptr<const SharedEvent>& shared,
                                                std::int64_t coalesced) {
  // The replaced event is removed and the new one appended, so events stay in
  // the order they happened (a metrics event queued after it is not overtaken).
  for (auto it = events_.rbegin(); it != events_.rend() && it->live; ++it) {
    if (!it->shared->event.has_iteration()) continue;
    const std::int64_t total = it->coalesced + 1 + coalesced;
    events_.erase(std::next(it).base());
    events_.push_back(WatcherEvent{std::move(shared), total, true});
    return true;
  }
  return false;
}

bool WatcherQueue::QueueLocked(std::shared_ptr<const SharedEvent> shared, bool live,
                               std::int64_t coalesced) {
  if (live && shared->event.has_iteration() && live_queued_ >= max_queue_) {
    // Full: coalesce into the newest queued live iteration event; as many
    // events to pop as before, so no notification is needed.
    if (ReplaceNewestIterationLocked(shared, coalesced)) return false;
    // Full of other events: this iteration is queued beyond the bound, and
    // the next ones coalesce into it.
  }
  events_.push_back(WatcherEvent{std::move(shared), coalesced, live});
  if (live) ++live_queued_;
  return true;
}

bool WatcherQueue::FlushHeldLocked() {
  if (!held_) return false;
  WatcherEvent held = std::move(*held_);
  held_.reset();
  last_iteration_ = clock_();
  return QueueLocked(std::move(held.shared), true, held.coalesced);
}

std::optional<WatcherQueue::Clock::time_point> WatcherQueue::ReleaseHeld() {
  bool added = false;
  {
    MutexLock lock(mutex_);
    if (!held_ || cancelled_) return std::nullopt;
    if (clock_() < held_until_) return held_until_;  // early (the clock is the queue's)
    added = FlushHeldLocked();
  }
  if (added) Notify();
  return std::nullopt;
}

bool WatcherQueue::holding() const {
  MutexLock lock(mutex_);
  return held_.has_value();
}

WatcherQueue::Added WatcherQueue::Append(
    const std::vector<std::shared_ptr<const SharedEvent>>& events, bool finish) {
  MutexLock lock(mutex_);
  Added added;
  if (cancelled_ || finished_) return added;
  for (const auto& shared : events) {
    const Added one = PushLocked(shared, shared->event.live(), shared->event.coalesced());
    added.notify |= one.notify;
    if (one.hold) added.hold = one.hold;
  }
  if (finish) {
    FlushHeldLocked();  // the newest iteration is not lost at the end
    added.hold.reset();
    finished_ = true;
    added.notify = true;
  } else if (!held_) {
    added.hold.reset();  // held, then flushed by a later event of the batch
  }
  return added;
}

void WatcherQueue::Finish() {
  {
    MutexLock lock(mutex_);
    if (finished_) return;
    FlushHeldLocked();
    finished_ = true;
  }
  Notify();
}

bool WatcherQueue::cancelled() const {
  MutexLock lock(mutex_);
  return cancelled_;
}

bool WatcherQueue::PopLocal(WatcherEvent* event) {
  MutexLock lock(mutex_);
  // A held iteration that is due goes out even if its timer has not fired yet.
  if (events_.empty() && held_ && !cancelled_ && clock_() >= held_until_) FlushHeldLocked();
  if (events_.empty()) return false;
  *event = std::move(events_.front());
  events_.pop_front();
  if (event->live) --live_queued_;
  return true;
}

bool WatcherQueue::TryPop(WatcherEvent* event) {
  if (PopLocal(event)) return true;
  // Empty: take what the fan-out has not handed out yet, so that an event
  // the session emitted before this call is never missed for want of the
  // fan-out thread having run.
  std::shared_ptr<EventFanout> source;
  {
    MutexLock lock(mutex_);
    source = source_.lock();
  }
  if (!source) return false;
  source->Deliver();
  return PopLocal(event);
}

bool WatcherQueue::TryPop(v1::SessionEvent* event) {
  WatcherEvent popped;
  if (!TryPop(&popped)) return false;
  popped.CopyTo(event);
  return true;
}

bool WatcherQueue::Done() const {
  MutexLock lock(mutex_);
  return cancelled_ || (finished_ && events_.empty());
}

void WatcherQueue::SetNotify(std::function<void()> notify) {
  MutexLock lock(mutex_);
  notify_ = std::move(notify);
}

void WatcherQueue::Cancel() {
  MutexLock lock(mutex_);
  cancelled_ = true;
  events_.clear();
  held_.reset();
  live_queued_ = 0;
  notify_ = nullptr;  // the stream is going away: never call into it again
}

std::size_t WatcherQueue::size() const {
  MutexLock lock(mutex_);
  return events_.size();
}

void WatcherQueue::Notify() {
  std::function<void()> notify;
  {
    MutexLock lock(mutex_);
    notify = notify_;
  }
  // Called outside the lock so that a notify that pops at once cannot deadlock.
  if (notify) notify();
}

// ---- FanoutDispatcher -----------------------------------------------------------

FanoutDispatcher::FanoutDispatcher() : thread_([this] { Loop(); }) {
  pthread_setname_np(thread_.native_handle(), "event-fanout");
}

FanoutDispatcher::~FanoutDispatcher() { Stop(); }

void FanoutDispatcher::Schedule(std::shared_ptr<EventFanout> fanout) {
  bool queued = false;
  {
    MutexLock lock(mutex_);
    if (!stopping_) {
      scheduled_.push_back(fanout);
      queued = true;
    }
  }
  // Notified outside the lock: woken with it held, the thread would only block on it.
  if (queued)
    wake_.NotifyOne();
  else
    fanout->Deliver();
}

void FanoutDispatcher::WakeAt(WatcherQueue::Clock::time_point when,
                              std::weak_ptr<WatcherQueue> queue) {
  {
    MutexLock lock(mutex_);
    if (stopping_) return;
    timers_.push_back(Timer{when, std::move(queue)});
    std::push_heap(timers_.begin(), timers_.end(), std::greater<>{});
  }
  wake_.NotifyOne();  // it may be sooner than what the thread waits for
}

void FanoutDispatcher::Stop() {
  {
    MutexLock lock(mutex_);
    stopping_ = true;
  }
  wake_.NotifyOne();
  if (thread_.joinable()) thread_.join();
}

void FanoutDispatcher::Loop() {
  MutexLock lock(mutex_);
  for (;;) {
    const auto ready = [this]() SLTUNE_REQUIRES(mutex_) {
      return stopping_ || !scheduled_.empty();  // more to run, or the end
    };
    if (timers_.empty())
      wake_.Wait(lock, ready);
    else
      wake_.WaitUntil(lock, timers_.front().when, ready);
    if (stopping_ && scheduled_.empty()) return;  // nothing left to run; timers are dropped
    std::vector<std::shared_ptr<EventFanout>> batch;
    batch.swap(scheduled_);
    std::vector<std::weak_ptr<WatcherQueue>> due;
    const auto now = WatcherQueue::Clock::now();
    while (!timers_.empty() && timers_.front().when <= now) {
      std::pop_heap(timers_.begin(), timers_.end(), std::greater<>{});
      due.push_back(std::move(timers_.back().queue));
      timers_.pop_back();
    }
    lock.Unlock();
    // Deliveries first: a held iteration they flush needs no release.
    for (const auto& fanout : batch) fanout->Deliver();
    batch.clear();  // a fan-out may die here: not under our lock
    std::vector<Timer> again;
    for (const auto& weak : due) {
      const std::shared_ptr<WatcherQueue> queue = weak.lock();
      if (!queue) continue;
      // Still early by the queue's clock: try again then, and not sooner than
      // a millisecond from now, so that a clock behind ours cannot make us spin.
      if (const auto when = queue->ReleaseHeld())
        again.push_back(Timer{std::max(*when, now + std::chrono::milliseconds(1)), weak});
    }
    due.clear();
    lock.Lock();
    for (Timer& timer : again) {
      timers_.push_back(std::move(timer));
      std::push_heap(timers_.begin(), timers_.end(), std::greater<>{});
    }
  }
}

// ---- EventFanout ----------------------------------------------------------------

EventFanout::EventFanout(FanoutDispatcher* dispatcher) : dispatcher_(dispatcher) {}

void EventFanout::Add(const std::shared_ptr<WatcherQueue>& queue) {
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  {
    MutexLock lock(deliver_mutex_);
    to_notify = DeliverLocked(/*finish_all=*/false);
    {
      MutexLock queue_lock(queue->mutex_);
      queue->source_ = weak_from_this();
    }
    watchers_.push_back(queue);
    watcher_count_.store(static_cast<int>(watchers_.size()));
  }
  for (const auto& q : to_notify) q->Notify();
}

void EventFanout::Publish(const v1::SessionEvent& event, bool ends) {
  // Nobody to tell: not even a copy. Add runs under the same session lock as
  // Publish, so a watcher being added cannot be missed.
  if (watcher_count_.load() == 0) return;
  bool schedule = false;
  {
    MutexLock lock(pending_mutex_);
    pending_.push_back(Pending{event, ends});
    has_pending_.store(true);
    schedule = !scheduled_;
    scheduled_ = true;
  }
  if (!schedule) return;  // a delivery is due already and will take this one too
  if (dispatcher_ != nullptr)
    dispatcher_->Schedule(shared_from_this());
  else
    Deliver();
}

void EventFanout::FinishAll() {
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  {
    MutexLock lock(deliver_mutex_);
    to_notify = DeliverLocked(/*finish_all=*/true);
  }
  for (const auto& q : to_notify) q->Notify();
}

bool EventFanout::Deliver() {
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  {
    // Taken even when nothing is pending: a delivery in progress on another
    // thread (which already took the pending events) is complete once we hold it.
    MutexLock lock(deliver_mutex_);
    if (has_pending_.load()) to_notify = DeliverLocked(/*finish_all=*/false);
  }
  // Outside our locks: a notify may pop, and popping may call Deliver.
  for (const auto& q : to_notify) q->Notify();
  return !to_notify.empty();
}

std::vector<std::shared_ptr<WatcherQueue>> EventFanout::DeliverLocked(bool finish_all) {
  std::vector<Pending> batch;
  {
    MutexLock lock(pending_mutex_);
    batch.swap(pending_);
    scheduled_ = false;
    has_pending_.store(false);
  }
  std::erase_if(watchers_, [](const auto& queue) { return queue->cancelled(); });
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  using SharedEvents = std::vector<std::shared_ptr<const SharedEvent>>;
  auto hand_out = [&](const SharedEvents& events, bool finish) SLTUNE_REQUIRES(deliver_mutex_) {
    for (const auto& queue : watchers_) {
      const WatcherQueue::Added added = queue->Append(events, finish);
      if (added.notify) to_notify.push_back(queue);
      // Without a dispatcher a held iteration goes out at the next TryPop once due.
      if (added.hold && dispatcher_ != nullptr) dispatcher_->WakeAt(*added.hold, queue);
    }
    if (finish) watchers_.clear();
  };
  SharedEvents events;
  for (Pending& pending : batch) {
    if (watchers_.empty()) break;
    auto shared = std::make_shared<SharedEvent>();
    shared->event = std::move(pending.event);
    shared->wire = shared->event.SerializeAsString();  // once, for every watcher
    events.push_back(std::move(shared));
    if (pending.ends) {
      hand_out(events, /*finish=*/true);
      events.clear();
    }
  }
  if (!events.empty()) hand_out(events, /*finish=*/false);
  if (finish_all) hand_out({}, /*finish=*/true);
  watcher_count_.store(static_cast<int>(watchers_.size()));
  // One notification per queue and batch.
  std::sort(to_notify.begin(), to_notify.end());
  to_notify.erase(std::unique(to_notify.begin(), to_notify.end()), to_notify.end());
  return to_notify;
}

}  // namespace sltune::server
