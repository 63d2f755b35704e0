// The WatchSession stream and the stream thread (watch_reactor.h).
#include "watch_reactor.h"

#include <exception>
#include <string>

#include "event_queue.h"
#include "tuner_service.h"

namespace sltune::server {

// ---- WatchPumps ------------------------------------------------------------

void WatchPumps::Schedule(WatchReactor* reactor) {
  bool post = false;
  {
    MutexLock lock(mutex_);
    pumps_.push_back(reactor);
    post = !posted_;
    posted_ = true;
  }
  // One task for every stream woken until it runs: one event wakes all the
  // watchers of a session at once.
  if (post) pool_.Post([this] { RunPumps(); });
}

void WatchPumps::RunPumps() {
  for (;;) {
    std::vector<WatchReactor*> batch;
    {
      MutexLock lock(mutex_);
      batch.swap(pumps_);
      if (batch.empty()) {
        posted_ = false;
        return;
      }
    }
    for (WatchReactor* reactor : batch) reactor->Pump();
  }
}

// ---- WatchReactor ----------------------------------------------------------

WatchReactor::WatchReactor(const Host& host, const v1::WatchSessionRequest& request)
    : host_(host), request_(request), wake_(std::make_shared<Wake>()) {
  wake_->reactor = this;  // not shared yet (constructors are not analysed)
  if (request_.max_queue() == 0) request_.set_max_queue(WatcherQueue::kDefaultMaxQueue);
  ++host_.open_streams;
}

void WatchReactor::Begin() {
  if (IsCancelled()) return FinishAsOwner(grpc::Status::CANCELLED);
  auto queue = [&]() -> core::StatusOr<std::shared_ptr<WatcherQueue>> {
    try {
      return host_.manager.Watch(request_);
    } catch (const std::exception& error) {
      return core::Internal(std::string("WatchSession: internal error: ") + error.what());
    }
  }();
  if (!queue.ok()) return FinishAsOwner(Logged("WatchSession", queue.status()));
  {
    MutexLock lock(wake_->mutex);
    queue_ = *queue;
  }
  queue_->SetNotify([wake = wake_] { OnQueueNotify(*wake); });
  // Headers now, before any event: a client that waits for them knows the
  // watch is registered and no later event will be missed.
  StartSendInitialMetadata();
  Pump();
}

void WatchReactor::OnWriteDone(bool ok) {
  // Not ok: the stream broke (client gone); OnCancel follows or has run.
  if (!ok) return FinishAsOwner(grpc::Status::CANCELLED);
  Pump();
}

void WatchReactor::OnCancel() {
  std::shared_ptr<WatcherQueue> queue;
  bool finish_now = false;
  {
    MutexLock lock(wake_->mutex);
    wake_->cancelled = true;
    queue = queue_;
    if (!wake_->busy && !wake_->finished) {
      wake_->busy = true;
      finish_now = true;
    }
  }
  // The session stops feeding this queue now, not when the last write drains.
  if (queue) queue->Cancel();
  if (finish_now) FinishAsOwner(grpc::Status::CANCELLED);
}

void WatchReactor::OnDone() {
  std::shared_ptr<WatcherQueue> queue;
  {
    MutexLock lock(wake_->mutex);
    wake_->reactor = nullptr;  // a late notify finds nobody
    queue = queue_;
  }
  if (queue) queue->Cancel();
  --host_.open_streams;
  delete this;
}

void WatchReactor::OnQueueNotify(Wake& wake) {
  WatchReactor* reactor = nullptr;
  {
    MutexLock lock(wake.mutex);
    if (wake.reactor == nullptr || wake.finished) return;
    if (wake.busy) {
      wake.notified = true;  // the owner pops again before letting go
      return;
    }
    wake.busy = true;
    reactor = wake.reactor;
  }
  // Alive until it finishes, and only its owner (now this pump) can finish it.
  reactor->host_.pumps.Schedule(reactor);
}

bool WatchReactor::IsCancelled() {
  MutexLock lock(wake_->mutex);
  return wake_->cancelled;
}

void WatchReactor::Pump() {
  for (;;) {
    {
      MutexLock lock(wake_->mutex);
      wake_->notified = false;
      if (wake_->cancelled) break;
    }
    if (PopNext()) {
      StartWrite(&write_);  // OnWriteDone continues, on a gRPC thread
      return;
    }
    if (queue_->Done()) {
      // The session ended (or the daemon is stopping, which a client
      // should tell apart: it may reconnect to the restarted daemon).
      return FinishAsOwner(host_.shutting_down() ? kShuttingDown : grpc::Status::OK);
    }
    if (host_.before_idle) host_.before_idle();
    MutexLock lock(wake_->mutex);
    // A cancel that came while we owned the stream left the finishing to us:
    // letting go now would leave nobody to finish it.
    if (wake_->cancelled) break;
    if (!wake_->notified) {
      wake_->busy = false;
      return;
    }
  }
  FinishAsOwner(grpc::Status::CANCELLED);
}

bool WatchReactor::PopNext() {
  WatcherEvent popped;
  if (!queue_->TryPop(&popped)) return false;
  if (popped.wire_is_exact()) {
    // Copied into a slice of our own: events are small, and the slice then
    // needs no tie to the shared event's lifetime.
    grpc::Slice bytes(popped.shared->wire);
    write_ = grpc::ByteBuffer(&bytes, 1);
    return true;
  }
  popped.CopyTo(&event_);
  bool own_buffer = false;
  write_.Clear();  // Serialize wants an empty buffer
  return grpc::SerializationTraits<v1::SessionEvent>::Serialize(event_, &write_, &own_buffer).ok();
}

void WatchReactor::FinishAsOwner(const grpc::Status& status) {
  {
    MutexLock lock(wake_->mutex);
    if (wake_->finished) return;
    wake_->finished = true;
  }
  Finish(status);
}

}  // namespace sltune::server
