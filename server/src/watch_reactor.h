// The WatchSession stream (tuner.proto): a write reactor with one write in
// flight, registered raw (ByteBuffer) so that it sends the bytes the fan-out
// serialized once for every watcher (event_queue.h). The mirror of the
// Calibrate stream (calibrate_stream.h). The queue's notify only signals it;
// the reactor pops the next event when its write completes, or on the stream
// thread (WatchPumps) when it was idle, where one task pumps every stream
// woken since the last one (a batch per event, not a task per watcher).
//
// Lifetime: gRPC deletes the reactor in OnDone; the queue's notify may run
// later and finds nobody (Wake).
//
// Locks (thread_annotations.h). A stream's Wake::mutex and WatchPumps' mutex_
// are leaves: each is held for a few assignments, never while calling the
// session manager, the queue or the other one.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <functional>
#include <memory>
#include <vector>

#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.grpc.pb.h"
#include "thread_annotations.h"
#include "worker_pool.h"

namespace sltune::server {

class WatchReactor;

// The stream thread: pumps the streams that were idle when their queue was
// notified, in batches.
class WatchPumps {
 public:
  WatchPumps() : pool_(1, "rpc-stream") {}
  // Pumps `reactor` (idle, claimed by the caller) on the stream thread.
  void Schedule(WatchReactor* reactor);
  // Runs the pumps already scheduled, then joins the thread.
  void Stop() { pool_.Stop(); }

 private:
  void RunPumps();

  WorkerPool pool_;  // one thread: pops for watch streams that were idle
  Mutex mutex_;
  std::vector<WatchReactor*> pumps_ SLTUNE_GUARDED_BY(mutex_);  // waiting for the stream thread
  // A RunPumps task is posted and has not emptied pumps_ yet.
  bool posted_ SLTUNE_GUARDED_BY(mutex_) = false;
};

// One stream. Exactly one party at a time may touch the writer: whoever set
// `busy` (the initial Watch call, a pump, or the write in flight). The queue's
// notify (on the fan-out's thread, or on whichever thread popped) never
// writes: when the stream is busy it only leaves a note (`notified`) for the
// current owner; when idle it claims the stream and hands it to the stream
// thread. Finish is called once, by the owner, or by OnCancel when nobody owns
// the stream.
class WatchReactor final : public grpc::ServerWriteReactor<grpc::ByteBuffer> {
 public:
  // What a stream uses of the service that opened it, which outlives it.
  struct Host {
    SessionManager& manager;
    WatchPumps& pumps;
    std::atomic<int>& open_streams;  // counted from construction to OnDone
    // True once the daemon stops: a stream that ends then finishes UNAVAILABLE.
    std::function<bool()> shutting_down;
    std::function<void()> before_idle;  // TunerServiceOptions::watch_before_idle
  };

  WatchReactor(const Host& host, const v1::WatchSessionRequest& request);

  // On the io pool: Watch() copies the history asked for, which can be long.
  void Begin();
  // Called by the owner of the stream: writes the next event, finishes, or
  // lets go of the stream when the queue is empty.
  void Pump();

  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  // Shared with the queue's notify, which may run after the reactor is gone:
  // the stream's ownership flags live here, next to the mutex guarding them,
  // so that the notify (which reaches them through `wake`, not the reactor)
  // and the reactor lock the same named capability.
  struct Wake {
    Mutex mutex;
    WatchReactor* reactor SLTUNE_GUARDED_BY(mutex) = nullptr;
    bool busy SLTUNE_GUARDED_BY(mutex) = true;  // Begin owns the stream first
    bool notified SLTUNE_GUARDED_BY(mutex) = false;
    bool cancelled SLTUNE_GUARDED_BY(mutex) = false;
    bool finished SLTUNE_GUARDED_BY(mutex) = false;
  };

  // On the fan-out's thread (or a popping one): must not block and never writes.
  static void OnQueueNotify(Wake& wake);
  bool IsCancelled();
  // The next event into write_: the fan-out's bytes when they are this
  // watcher's event exactly (the usual case), else serialized here (history,
  // coalesced iterations). False when none is queued.
  bool PopNext();
  void FinishAsOwner(const grpc::Status& status);

  const Host& host_;
  v1::WatchSessionRequest request_;
  std::shared_ptr<Wake> wake_;
  std::shared_ptr<WatcherQueue> queue_;  // set once by Begin, under wake_->mutex
  v1::SessionEvent event_;               // scratch for events serialized here
  grpc::ByteBuffer write_;               // the write in flight
};

}  // namespace sltune::server
