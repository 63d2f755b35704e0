// One pose of a calibration target, captured through any rig (after Moreno and
// Taubin, 3DIMPVT 2012; docs/calibration.md): a lit image for the camera's
// chessboard corners, then ground truth (Gray + phase shift, cross-validated,
// core/ground_truth.h) along columns and along rows, which gives every lit
// pixel its projector (column, row); the projector's corners follow by local
// homographies around each camera corner (sltune/scan/projector_corners.h).
// Works through the Rig interface only: the same for the virtual rig's
// scripted poses and for a board that a person holds in front of a real rig.
#pragma once

#include <functional>
#include <string>
#include <string_view>

#include "sltune/core/status.h"
#include "sltune/devices/rig.h"
#include "sltune/scan/board.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/camera_corners.h"
#include "sltune/scan/projector_corners.h"

namespace sltune::devices {

inline constexpr int kMaxLitRetakes = 8;  // 0.9^8 = 0.43 of full white at the last

struct CalibrationCaptureOptions {
  scan::BoardSpec board;
  scan::ProjectorCornerOptions projector_corners;

  core::Status Check() const;
};

// What one pose gave. A board that is not found, or corners the decoded maps
// do not cover, are not errors: the pose is refused (`found` false) with the
// reason, so an interactive loop can ask for another pose.
struct CapturedPose {
  int scripted_pose = -1;       // the virtual rig's pose index, -1 = the scene as it stands
  bool found = false;           // every corner found in the camera and the projector
  std::string failure;          // why not, when !found
  int camera_corners = 0;       // corners found in the lit image (0: board not found)
  long long decoded_pixels = 0; // pixels with a cross-validated column and row
  // The white level of the lit image's frames (1 = full white) and the pixels
  // around the board still at full scale in some frame of it (0 unless even
  // the lowest level saturates): see CaptureCalibrationPose.
  float lit_level = 1.0f;
  long long lit_saturated_pixels = 0;
  scan::PoseObservation observation;  // when found
};

// Called before each step ("lit image", "columns", "rows", "corners") so that a
// long capture can report progress; an error it returns ends the capture with
// that error (a client that went away, a daemon that stops).
using PoseProgress = std::function<core::Status(std::string_view phase)>;

// The lit image is taken again at a lower white level (x 0.9, at most
// kMaxLitRetakes times) while a pixel around the found board is at full scale
// in any of its frames: a clipped white square skews every corner finder
// (measured on sim:calib, where full white clips up to half the board at
// 0.72-0.85 m: both focal lengths +0.10%, docs/calibration.md "Corner bias").
// The rig must be acquired by `owner` and support row patterns
// (RigDescription::supports_rows). Errors: the rig's (capture failures) and
// FAILED_PRECONDITION for a rig without rows, naming it.
core::StatusOr<CapturedPose> CaptureCalibrationPose(Rig& rig, std::string_view owner, int scripted_pose,
                                                    const CalibrationCaptureOptions& options,
                                                    const PoseProgress& progress = {});

}  // namespace sltune::devices
