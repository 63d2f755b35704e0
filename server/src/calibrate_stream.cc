#include "calibrate_stream.h"

#include <utility>

#include "spec_convert.h"
#include "tuner_service.h"

namespace sltune::server {

CalibrateReactor::CalibrateReactor(RigOperations& operations, const v1::CalibrateRequest& request,
                                   std::function<bool()> shutting_down)
    : operations_(operations),
      request_(request),
      arrival_check_(
          Guarded("Calibrate", [&] { return BoardOfRequest(request.board()).status(); })),
      shutting_down_(std::move(shutting_down)) {}

void CalibrateReactor::Run() {
  if (shutting_down_()) return FinishWhenWritten(kShuttingDown);
  if (cancelled_.load()) return FinishWhenWritten(grpc::Status::CANCELLED);
  if (!arrival_check_.ok()) return FinishWhenWritten(Logged("Calibrate", arrival_check_));
  // Headers first: a client sees the call accepted before the first capture ends.
  StartSendInitialMetadata();
  const core::Status status = Guarded("Calibrate", [&] {
    return operations_.Calibrate(
        request_, [this](const v1::CalibrationEvent& event) { Emit(event); },
        [this] { return cancelled_.load() || shutting_down_(); });
  });
  if (cancelled_.load()) return FinishWhenWritten(grpc::Status::CANCELLED);
  if (!status.ok() && shutting_down_()) return FinishWhenWritten(kShuttingDown);
  FinishWhenWritten(Logged("Calibrate", status));
}

void CalibrateReactor::Emit(const v1::CalibrationEvent& event) {
  const v1::CalibrationEvent* first = nullptr;
  {
    MutexLock lock(mutex_);
    if (broken_ || finished_) return;
    pending_.push_back(event);
    if (writing_) return;
    writing_ = true;
    first = &pending_.front();
  }
  // The front stays in pending_ (a deque keeps its address) until OnWriteDone.
  StartWrite(first);
}

void CalibrateReactor::OnWriteDone(bool ok) {
  const v1::CalibrationEvent* next = nullptr;
  bool finish = false;
  grpc::Status status;
  {
    MutexLock lock(mutex_);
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
  if (next) StartWrite(next);
  if (finish) Finish(status);
}

void CalibrateReactor::OnCancel() { cancelled_.store(true); }

void CalibrateReactor::FinishWhenWritten(const grpc::Status& status) {
  {
    MutexLock lock(mutex_);
    job_done_ = true;
    final_status_ = status;
    if (writing_ || finished_) return;  // OnWriteDone finishes after the last write
    finished_ = true;
  }
  Finish(status);
}

}  // namespace sltune::server
