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

#include <functional>

#include "job_stream_reactor.h"
#include "sltune/server/rig_operations.h"
#include "sltune/v1/tuner.grpc.pb.h"

namespace sltune::server {

class ShowReactor final : public JobStreamReactor<v1::ShowOnRigEvent> {
 public:
  // `operations` must outlive the reactor; `shutting_down` tells the job the
  // daemon stops; `on_done` runs once the reactor is done (the service's count).
  ShowReactor(RigOperations& operations, const v1::ShowOnRigRequest& request, std::function<bool()> shutting_down,
              std::function<void()> on_done);

  // The job, on a pool thread: holds the rig, then finishes the stream.
  void Run();

  void OnCancel() override;
  void OnDone() override;

 private:
  bool cancelled() SLTUNE_EXCLUDES(stop_mutex_);
  // True once stopped (cancelled, or the daemon stops); false after `seconds`.
  bool WaitForStop(double seconds) SLTUNE_EXCLUDES(stop_mutex_);

  RigOperations& operations_;
  const v1::ShowOnRigRequest request_;
  const std::function<bool()> shutting_down_;
  const std::function<void()> on_done_;
  Mutex stop_mutex_;
  CondVar stop_;  // OnCancel wakes WaitForStop
  bool cancelled_ SLTUNE_GUARDED_BY(stop_mutex_) = false;
};

}  // namespace sltune::server
