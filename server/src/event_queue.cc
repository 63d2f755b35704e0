#include "event_queue.h"

#include <pthread.h>

#include <algorithm>
#include <iterator>
#include <utility>

namespace sltune::server {

void WatcherEvent::CopyTo(v1::SessionEvent* out) const {
  *out = shared->event;
  out->set_coalesced(coalesced);
  out->set_live(live);
}

// ---- WatcherQueue ---------------------------------------------------------------

WatcherQueue::WatcherQueue(int max_queue) : max_queue_(max_queue) {}

void WatcherQueue::Push(const v1::SessionEvent& event) {
  auto shared = std::make_shared<SharedEvent>();
  shared->event = event;
  {
    std::lock_guard lock(mutex_);
    if (cancelled_ || finished_) return;
    if (!PushLocked(std::move(shared), event.live(), event.coalesced())) return;
  }
  Notify();
}

bool WatcherQueue::PushLocked(std::shared_ptr<const SharedEvent> shared, bool live, std::int64_t coalesced) {
  if (live && shared->event.has_iteration() && live_queued_ >= max_queue_) {
    // Full: coalesce into the newest queued live iteration event. It is
    // removed and the new one appended, so events stay in the order they
    // happened (a metrics event queued after it is not overtaken).
    for (auto it = events_.rbegin(); it != events_.rend() && it->live; ++it) {
      if (!it->shared->event.has_iteration()) continue;
      const std::int64_t total = it->coalesced + 1 + coalesced;
      events_.erase(std::next(it).base());
      events_.push_back(WatcherEvent{std::move(shared), total, true});
      return false;  // as many events to pop as before: no notification needed
    }
    // Full of other events: this iteration is queued beyond the bound, and
    // the next ones coalesce into it.
  }
  events_.push_back(WatcherEvent{std::move(shared), coalesced, live});
  if (live) ++live_queued_;
  return true;
}

bool WatcherQueue::Append(const std::vector<std::shared_ptr<const SharedEvent>>& events, bool finish) {
  std::lock_guard lock(mutex_);
  if (cancelled_ || finished_) return false;
  bool added = false;
  for (const auto& shared : events) added |= PushLocked(shared, shared->event.live(), shared->event.coalesced());
  if (finish) finished_ = true;
  return added || finish;
}

void WatcherQueue::Finish() {
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    finished_ = true;
  }
  Notify();
}

bool WatcherQueue::cancelled() const {
  std::lock_guard lock(mutex_);
  return cancelled_;
}

bool WatcherQueue::PopLocal(WatcherEvent* event) {
  std::lock_guard lock(mutex_);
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
    std::lock_guard lock(mutex_);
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
  std::lock_guard lock(mutex_);
  return cancelled_ || (finished_ && events_.empty());
}

void WatcherQueue::SetNotify(std::function<void()> notify) {
  std::lock_guard lock(mutex_);
  notify_ = std::move(notify);
}

void WatcherQueue::Cancel() {
  std::lock_guard lock(mutex_);
  cancelled_ = true;
  events_.clear();
  live_queued_ = 0;
  notify_ = nullptr;  // the stream is going away: never call into it again
}

std::size_t WatcherQueue::size() const {
  std::lock_guard lock(mutex_);
  return events_.size();
}

void WatcherQueue::Notify() {
  std::function<void()> notify;
  {
    std::lock_guard lock(mutex_);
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
    std::lock_guard lock(mutex_);
    if (!stopping_) {
      scheduled_.push_back(fanout);
      queued = true;
    }
  }
  // Notified outside the lock: woken with it held, the thread would only block on it.
  if (queued)
    wake_.notify_one();
  else
    fanout->Deliver();
}

void FanoutDispatcher::Stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
}

void FanoutDispatcher::Loop() {
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stopping_ || !scheduled_.empty(); });
    if (scheduled_.empty()) return;  // stopping, and nothing left to run
    std::vector<std::shared_ptr<EventFanout>> batch;
    batch.swap(scheduled_);
    lock.unlock();
    for (const auto& fanout : batch) fanout->Deliver();
    batch.clear();  // a fan-out may die here: not under our lock
    lock.lock();
  }
}

// ---- EventFanout ----------------------------------------------------------------

EventFanout::EventFanout(FanoutDispatcher* dispatcher) : dispatcher_(dispatcher) {}

void EventFanout::Add(const std::shared_ptr<WatcherQueue>& queue) {
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  {
    std::lock_guard lock(deliver_mutex_);
    to_notify = DeliverLocked(/*finish_all=*/false);
    {
      std::lock_guard queue_lock(queue->mutex_);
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
    std::lock_guard lock(pending_mutex_);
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
    std::lock_guard lock(deliver_mutex_);
    to_notify = DeliverLocked(/*finish_all=*/true);
  }
  for (const auto& q : to_notify) q->Notify();
}

bool EventFanout::Deliver() {
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  {
    // Taken even when nothing is pending: a delivery in progress on another
    // thread (which already took the pending events) is complete once we hold it.
    std::lock_guard lock(deliver_mutex_);
    if (has_pending_.load()) to_notify = DeliverLocked(/*finish_all=*/false);
  }
  // Outside our locks: a notify may pop, and popping may call Deliver.
  for (const auto& q : to_notify) q->Notify();
  return !to_notify.empty();
}

std::vector<std::shared_ptr<WatcherQueue>> EventFanout::DeliverLocked(bool finish_all) {
  std::vector<Pending> batch;
  {
    std::lock_guard lock(pending_mutex_);
    batch.swap(pending_);
    scheduled_ = false;
    has_pending_.store(false);
  }
  std::erase_if(watchers_, [](const auto& queue) { return queue->cancelled(); });
  std::vector<std::shared_ptr<WatcherQueue>> to_notify;
  auto hand_out = [&](const std::vector<std::shared_ptr<const SharedEvent>>& events, bool finish) {
    for (const auto& queue : watchers_)
      if (queue->Append(events, finish)) to_notify.push_back(queue);
    if (finish) watchers_.clear();
  };
  std::vector<std::shared_ptr<const SharedEvent>> events;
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
