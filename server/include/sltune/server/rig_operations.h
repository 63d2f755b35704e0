// The one-off rig operations of the daemon (tuner.proto's Evaluate, Decode,
// CheckRig, Calibrate and Scan): not session operations, each borrows a rig
// for its own duration from the session manager's lender, taking patterns and
// a decoder from a request or from a session's result. The Tuner service
// (tuner_service.h) calls them off its callback threads: they block (capture,
// decode, maybe decoder tuning). No gRPC here, as in session_manager.h.
#pragma once

#include <functional>

#include "sltune/core/status.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

class RigOperations {
 public:
  virtual ~RigOperations() = default;

  // Patterns and a decoder scored on a rig (maybe after tuning the decoder),
  // or applied to a client's images.
  virtual core::StatusOr<v1::EvaluateResponse> Evaluate(const v1::EvaluateRequest& request) = 0;
  virtual core::StatusOr<v1::DecodeResponse> Decode(const v1::DecodeRequest& request) = 0;
  // Measures a rig (devices::hw::CheckRig, docs/hardware.md), taking it as an
  // evaluation does: FAILED_PRECONDITION naming the holder of a busy physical rig.
  virtual core::StatusOr<v1::RigCheckReport> CheckRig(const v1::CheckRigRequest& request) = 0;

  // 3D scanning (docs/calibration.md, docs/scanning.md). Calibrate hands each
  // event to `emit` as it happens (the last one the result, when there are
  // enough poses) and stops with CANCELLED between captures once `cancelled`
  // returns true (the client went away).
  using CalibrationSink = std::function<void(const v1::CalibrationEvent& event)>;
  virtual core::Status Calibrate(const v1::CalibrateRequest& request, const CalibrationSink& emit,
                                 const std::function<bool()>& cancelled) = 0;
  virtual core::StatusOr<v1::ScanResponse> Scan(const v1::ScanRequest& request) = 0;

  // Setting a rig up (tuner.proto's ShowOnRig, PreviewRig, RigExposure).
  // ShowOnRig holds the rig with the frame shown, hands `emit` the first
  // event, then calls `wait_for_stop(seconds)` (true: stopped, the client
  // went away or the daemon stops; false: the seconds passed) until the
  // timeout passes, and releases the rig on every path out.
  using ShowSink = std::function<void(const v1::ShowOnRigEvent& event)>;
  virtual core::Status ShowOnRig(const v1::ShowOnRigRequest& request, const ShowSink& emit,
                                 const std::function<bool(double seconds)>& wait_for_stop) = 0;
  virtual core::StatusOr<v1::PreviewRigResponse> PreviewRig(const v1::PreviewRigRequest& request) = 0;
  virtual core::StatusOr<v1::RigExposureResponse> RigExposure(const v1::RigExposureRequest& request) = 0;

 protected:
  RigOperations() = default;
};

}  // namespace sltune::server
