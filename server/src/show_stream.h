// The ShowOnRig stream (tuner.proto): a write reactor whose job, on the
// service's show pool, holds the rig with a frame shown until the client
// cancels, the timeout passes or the daemon stops. The job writes one event
// when the frame is up (and a last one when the timeout ends it); it waits on
// a condition variable that OnCancel signals, so nothing blocks on a gRPC
// thread and the rig is released as soon as the client goes away.
//
// Lifetime: gRPC deletes the reactor in OnDone, which follows Finish; Finish
// is called only after the job returned.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>

#include "sltune/server/rig_operations.h"
#include "sltune/v1/tuner.grpc.pb.h"

namespace sltune::server {

class ShowReactor final : public grpc::ServerWriteReactor<v1::ShowOnRigEvent> {
 public:
  // `operations` must outlive the reactor; `shutting_down` tells the job the
  // daemon stops; `on_done` runs once the reactor is done (the service's count).
  ShowReactor(RigOperations& operations, const v1::ShowOnRigRequest& request, std::function<bool()> shutting_down,
              std::function<void()> on_done);

  // The job, on a pool thread: holds the rig, then finishes the stream.
  void Run();

  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  void Emit(const v1::ShowOnRigEvent& event);
  // True once stopped (cancelled, or the daemon stops); false after `seconds`.
  bool WaitForStop(double seconds);
  void FinishWhenWritten(const grpc::Status& status);

  RigOperations& operations_;
  const v1::ShowOnRigRequest request_;
  const std::function<bool()> shutting_down_;
  const std::function<void()> on_done_;
  std::mutex mutex_;
  std::condition_variable stop_;
  bool cancelled_ = false;
  std::deque<v1::ShowOnRigEvent> pending_;  // front: the write in flight when writing_
  bool writing_ = false;
  bool broken_ = false;
  bool job_done_ = false;
  bool finished_ = false;
  grpc::Status final_status_;
};

}  // namespace sltune::server
