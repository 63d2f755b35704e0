// One calibration through a rig (docs/calibration.md, "The procedure"): each
// pose captured by CaptureCalibrationPose, judged by scan::AssessPose against
// the poses kept so far (a pose that adds nothing, e.g. a repeat, is refused),
// then scan::Calibrate over the kept ones. The one home of that loop: the
// daemon's Calibrate (which turns each outcome into its stream's event) and
// the doc generators (tools/scanning_report/) call it, so a page calibrates
// as `sltune calibrate` does.
#pragma once

#include <functional>
#include <opencv2/core/types.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/devices/calibration_capture.h"
#include "sltune/devices/rig.h"
#include "sltune/scan/calibration.h"

namespace sltune::devices {

struct CalibrationLoopOptions {
  CalibrationCaptureOptions capture;  // the board, the projector corners' options
  // The poses to capture, in order: a virtual rig's scripted pose, or -1 for
  // the scene as it stands (a live pose: someone holds the board).
  std::vector<int> poses;
  // Seconds to wait before each live pose but the first, for the board to move.
  double live_interval_s = 0;
  scan::PoseContributionOptions contribution;
  scan::CalibrationOptions calibration;
  // Put before the rig's own errors (a capture that fails), so that the
  // caller's messages name its rig, e.g. the daemon's `rig "sim:calib": `.
  std::string capture_error_prefix;
};

// What one pose gave, and whether the calibration keeps it.
struct PoseOutcome {
  int index = 0;  // in CalibrationLoopOptions::poses
  CapturedPose captured;
  bool accepted = false;
  // Why refused (the capture's failure, AssessPose's error, or why the pose
  // adds nothing), or why it adds something.
  std::string reason;
  // AssessPose's figures (RMS, coverage), when the board was found and it ran.
  std::optional<scan::PoseContribution> assessment;
};

struct CalibrationLoopCallbacks {
  // Before each step: pose `pose` of `poses`, `phase` = "move the board" (with
  // the wait), a capture step ("lit image", "columns", ...), or "calibrating"
  // (pose = poses) before the fit.
  std::function<void(int pose, int poses, std::string_view phase, double wait_s)> progress;
  // Once per captured pose, in order, with its outcome.
  std::function<void(const PoseOutcome&)> pose;
  // Asked before each step and while waiting: true ends the calibration with
  // FAILED_PRECONDITION(stopped_message) (a client that went away, a daemon
  // that stops).
  std::function<bool()> stop;
  std::string stopped_message = "calibration stopped";
};

struct CalibrationPoses {
  std::vector<scan::PoseObservation> kept;  // the prior poses, then the accepted ones
  std::vector<PoseOutcome> outcomes;        // one per captured pose
  cv::Size camera_size, projector_size;     // the rig's, for the fit
};

// Captures options.poses through `rig` (acquired by `owner`; it must support
// rows), each assessed against `prior` and the poses accepted before it.
// Errors: the capture's (after options.capture_error_prefix; bad capture
// options among them), INVALID_ARGUMENT for bad contribution options, and the stop.
core::StatusOr<CalibrationPoses> CaptureCalibrationPoses(
    Rig& rig, std::string_view owner, std::vector<scan::PoseObservation> prior,
    const CalibrationLoopOptions& options, const CalibrationLoopCallbacks& callbacks = {});

// scan::Calibrate over poses.kept; nullopt (no fit) with fewer than
// options.calibration.min_poses kept poses. Needs no rig: the caller may free
// it first. Errors: the stop, and the fit's prefixed "calibration: ".
core::StatusOr<std::optional<scan::Calibration>> FitCalibration(
    const CalibrationPoses& poses, const CalibrationLoopOptions& options,
    const CalibrationLoopCallbacks& callbacks = {});

struct CalibrationThroughRig {
  CalibrationPoses poses;
  std::optional<scan::Calibration> calibration;  // nullopt: too few poses kept
};

// CaptureCalibrationPoses, then FitCalibration.
core::StatusOr<CalibrationThroughRig> CalibrateThroughRig(
    Rig& rig, std::string_view owner, std::vector<scan::PoseObservation> prior,
    const CalibrationLoopOptions& options, const CalibrationLoopCallbacks& callbacks = {});

}  // namespace sltune::devices
