// A server-streaming reactor fed by a job on a pool thread (Calibrate,
// ShowOnRig): the job emits events, the reactor writes them in order with one
// write in flight, and finishes with the job's status once the last write is
// done. Nothing blocks on a gRPC thread: Emit only queues, OnWriteDone only
// starts the next write. A failed write (the client is gone) drops the rest.
//
// Lifetime: gRPC deletes the derived reactor in OnDone, which follows Finish;
// Finish is called only after FinishWhenWritten, which the job calls last, so
// the job never outlives the reactor.
#pragma once

#include <grpcpp/grpcpp.h>

#include <deque>

#include "thread_annotations.h"

namespace sltune::server {

template <typename Event>
class JobStreamReactor : public grpc::ServerWriteReactor<Event> {
 public:
  void OnWriteDone(bool ok) final {
    const Event* next = nullptr;
    bool finish = false;
    grpc::Status status;
    {
      MutexLock lock(write_mutex_);
      pending_.pop_front();
      if (!ok) {
        broken_ = true;  // the client is gone; OnCancel follows or has run
        pending_.clear();
      }
      if (!pending_.empty()) {
        next = &pending_.front();
      } else {
        writing_ = false;
        if (job_done_ && !finished_) {
          finished_ = true;
          finish = true;
          status = final_status_;
        }
      }
    }
    if (next) this->StartWrite(next);
    if (finish) this->Finish(status);
  }

 protected:
  // Queues `event` and starts its write unless one is in flight (the job's thread).
  void Emit(const Event& event) SLTUNE_EXCLUDES(write_mutex_) {
    const Event* first = nullptr;
    {
      MutexLock lock(write_mutex_);
      if (broken_ || finished_) return;
      pending_.push_back(event);
      if (writing_) return;
      writing_ = true;
      first = &pending_.front();
    }
    // The front stays in pending_ (a deque keeps its address) until OnWriteDone.
    this->StartWrite(first);
  }

  // The job's last call: finishes now, or after the write in flight.
  void FinishWhenWritten(const grpc::Status& status) SLTUNE_EXCLUDES(write_mutex_) {
    {
      MutexLock lock(write_mutex_);
      job_done_ = true;
      final_status_ = status;
      if (writing_ || finished_) return;  // OnWriteDone finishes after the last write
      finished_ = true;
    }
    this->Finish(status);
  }

 private:
  Mutex write_mutex_;
  // Front: the write in flight when writing_ (a deque keeps its address).
  std::deque<Event> pending_ SLTUNE_GUARDED_BY(write_mutex_);
  bool writing_ SLTUNE_GUARDED_BY(write_mutex_) = false;
  bool broken_ SLTUNE_GUARDED_BY(write_mutex_) = false;  // a write failed: drop the rest
  bool job_done_ SLTUNE_GUARDED_BY(write_mutex_) = false;
  bool finished_ SLTUNE_GUARDED_BY(write_mutex_) = false;
  grpc::Status final_status_ SLTUNE_GUARDED_BY(write_mutex_);
};

}  // namespace sltune::server
