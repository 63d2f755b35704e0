// The Calibrate stream (tuner.proto): a JobStreamReactor (one write in
// flight) fed by a calibration job on the service's calibration pool; events
// are few (about five per pose). OnCancel only raises a flag that the job
// reads between captures.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <functional>

#include "sltune/server/rig_operations.h"
#include "sltune/v1/tuner.grpc.pb.h"
#include "job_stream_reactor.h"

namespace sltune::server {

class CalibrateReactor final : public JobStreamReactor<v1::CalibrationEvent> {
 public:
  // `operations` must outlive the reactor; `shutting_down` tells the job the
  // daemon stops. Construct it on the gRPC thread (see arrival_check_).
  CalibrateReactor(RigOperations& operations, const v1::CalibrateRequest& request,
                   std::function<bool()> shutting_down);

  // The job, on a pool thread: calibrates, emitting events, then finishes the stream.
  void Run();

  void OnCancel() override;
  void OnDone() override { delete this; }

 private:

  RigOperations& operations_;
  const v1::CalibrateRequest request_;
  // The checks of floating-point fields, made in the constructor, on the
  // gRPC thread: the pool's threads flush denormals (float_environment.h),
  // where a subnormal reads as 0 and would be reported as 0.
  const core::Status arrival_check_;
  const std::function<bool()> shutting_down_;
  std::atomic<bool> cancelled_{false};
};

}  // namespace sltune::server
