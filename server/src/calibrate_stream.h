// The Calibrate stream (tuner.proto): a write reactor with one write in
// flight, fed by a calibration job that runs on the service's calibration
// pool. The job emits events as it goes; the reactor writes them in order and
// finishes with the job's status once the last write is done. Nothing blocks
// on a gRPC thread: Emit only queues (events are few: about five per pose),
// OnCancel only raises a flag that the job reads between captures.
//
// Lifetime: gRPC deletes the reactor in OnDone, which follows Finish; Finish
// is called only after the job returned, so the job never outlives it.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <deque>
#include <functional>

#include "sltune/server/rig_operations.h"
#include "sltune/v1/tuner.grpc.pb.h"
#include "thread_annotations.h"

namespace sltune::server {

class CalibrateReactor final : public grpc::ServerWriteReactor<v1::CalibrationEvent> {
 public:
  // `operations` must outlive the reactor; `shutting_down` tells the job the
  // daemon stops. Construct it on the gRPC thread (see arrival_check_).
  CalibrateReactor(RigOperations& operations, const v1::CalibrateRequest& request,
                   std::function<bool()> shutting_down);

  // The job, on a pool thread: calibrates, emitting events, then finishes the stream.
  void Run();

  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override { delete this; }

 private:
  void Emit(const v1::CalibrationEvent& event) SLTUNE_EXCLUDES(mutex_);
  void FinishWhenWritten(const grpc::Status& status) SLTUNE_EXCLUDES(mutex_);

  RigOperations& operations_;
  const v1::CalibrateRequest request_;
  // The checks of floating-point fields, made in the constructor, on the
  // gRPC thread: the pool's threads flush denormals (float_environment.h),
  // where a subnormal reads as 0 and would be reported as 0.
  const core::Status arrival_check_;
  const std::function<bool()> shutting_down_;
  std::atomic<bool> cancelled_{false};
  Mutex mutex_;
  // Front: the write in flight when writing_ (a deque keeps its address).
  std::deque<v1::CalibrationEvent> pending_ SLTUNE_GUARDED_BY(mutex_);
  bool writing_ SLTUNE_GUARDED_BY(mutex_) = false;
  bool broken_ SLTUNE_GUARDED_BY(mutex_) =
      false;  // a write failed: the client is gone, drop the rest
  bool job_done_ SLTUNE_GUARDED_BY(mutex_) = false;
  bool finished_ SLTUNE_GUARDED_BY(mutex_) = false;
  grpc::Status final_status_ SLTUNE_GUARDED_BY(mutex_);
};

}  // namespace sltune::server
