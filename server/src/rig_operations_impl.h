// The rig operations (sltune/server/rig_operations.h) on the session manager's rig lender
// (rig_lender.h) and its sessions' results (result_source.h). Their bodies:
//   rig_operations.cc    Evaluate, Decode and CheckRig
//   rig_scanning.cc      Calibrate and Scan
//   rig_setup.cc         ShowOnRig, PreviewRig and RigExposure
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "result_source.h"
#include "rig_lender.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"
#include "sltune/server/rig_operations.h"
#include "thread_annotations.h"

namespace sltune::server {

// A sub-column map turned into depth and points through a client's
// calibration, which must be for the images' size (Decode), with the pixels
// the lit mask and the neighbourhood check refused counted as theirs
// (devices::CountRefusedPixels), as a scan counts them.
core::StatusOr<v1::ScanGeometry> TriangulatedGeometry(const scan::Calibration& calibration,
                                                      const std::vector<float>& column, int width,
                                                      int height,
                                                      const scan::TriangulationOptions& options,
                                                      long long unlit, long long inconsistent);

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
  core::Status ShowOnRig(const v1::ShowOnRigRequest& request, const ShowSink& emit,
                         const std::function<bool(double seconds)>& wait_for_stop) override;
  core::StatusOr<v1::PreviewRigResponse> PreviewRig(const v1::PreviewRigRequest& request) override;
  core::StatusOr<v1::RigExposureResponse> RigExposure(const v1::RigExposureRequest& request) override;

 private:
  // A ShowOnRig holding a rig now: PreviewRig grabs under its owner, one grab
  // at a time (grab_), and the show releases the rig only between grabs.
  struct ActiveShow {
    std::string owner;
    devices::Rig* rig = nullptr;
    std::string frame;  // SetupFrame::ToString
    Mutex grab;
  };
  // The latest show of `spec`, null when none holds it.
  std::shared_ptr<ActiveShow> ShowOf(const std::string& spec) const SLTUNE_EXCLUDES(shows_mutex_);

  // A call's reads of session results (each one once).
  ResultSource Results() const { return ResultSource(load_result_); }

  RigLender& lender_;
  const ResultLoader load_result_;
  mutable Mutex shows_mutex_;
  std::map<std::string, std::shared_ptr<ActiveShow>> shows_ SLTUNE_GUARDED_BY(shows_mutex_);
};

}  // namespace sltune::server
