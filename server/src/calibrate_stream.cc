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

void CalibrateReactor::OnCancel() { cancelled_.store(true); }

}  // namespace sltune::server
