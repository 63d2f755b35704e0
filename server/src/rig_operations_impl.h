// The rig operations (sltune/server/rig_operations.h) on the session manager's rig lender
// (rig_lender.h) and its sessions' results (result_source.h). Their bodies:
//   rig_operations.cc    Evaluate, Decode and CheckRig
//   rig_scanning.cc      Calibrate and Scan
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "result_source.h"
#include "rig_lender.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"
#include "sltune/server/rig_operations.h"

namespace sltune::server {

// A sub-column map turned into depth and points through a client's
// calibration, which must be for the images' size (Decode and Scan).
core::StatusOr<v1::ScanGeometry> TriangulatedGeometry(const scan::Calibration& calibration,
                                                      const std::vector<float>& column, int width,
                                                      int height,
                                                      const scan::TriangulationOptions& options);

class RigOperationsImpl final : public RigOperations {
 public:
  // Both must outlive the operations.
  RigOperationsImpl(RigLender& lender, ResultLoader load_result)
      : lender_(lender), load_result_(std::move(load_result)) {}

  core::StatusOr<v1::EvaluateResponse> Evaluate(const v1::EvaluateRequest& request) override;
  core::StatusOr<v1::DecodeResponse> Decode(const v1::DecodeRequest& request) override;
  core::StatusOr<v1::RigCheckReport> CheckRig(const v1::CheckRigRequest& request) override;
  core::Status Calibrate(const v1::CalibrateRequest& request, const CalibrationSink& emit,
                         const std::function<bool()>& cancelled) override;
  core::StatusOr<v1::ScanResponse> Scan(const v1::ScanRequest& request) override;

 private:
  // A call's reads of session results (each one once).
  ResultSource Results() const { return ResultSource(load_result_); }

  RigLender& lender_;
  const ResultLoader load_result_;
};

}  // namespace sltune::server
