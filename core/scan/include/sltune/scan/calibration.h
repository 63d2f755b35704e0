// Projector-camera calibration from chessboard poses (SCANNING.md,
// "Calibration"; docs/calibration.md): cv::calibrateCamera on each device,
// then cv::stereoCalibrate for the extrinsics, with outlier poses dropped and
// reported. Conventions are OpenCV's: the camera is the first device, the
// projector the second (an inverse camera of N columns x R rows), and
// X_p = R X_c + T; the baseline is |T|. Image coordinates put pixel (0, 0)'s
// centre at (0, 0).
#pragma once

#include <array>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core/matx.hpp>
#include <opencv2/core/types.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/board.h"
#include "sltune/scan/limits.h"

namespace sltune::scan {

// Limits: sltune/scan/limits.h.

// One pinhole device with OpenCV's distortion model.
struct DeviceIntrinsics {
  int width = 0, height = 0;
  // [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]: OpenCV's model has no skew.
  cv::Matx33d matrix = cv::Matx33d::eye();
  std::array<double, 5> distortion{};  // k1 k2 p1 p2 k3
  // This device's reprojection RMS (pixels) over the used poses, in the final
  // (stereo) model.
  double rms_px = 0.0;

  double fx() const { return matrix(0, 0); }
  double fy() const { return matrix(1, 1); }
  double cx() const { return matrix(0, 2); }
  double cy() const { return matrix(1, 2); }
  // Sizes in kDeviceSideRange, fx and fy in kFocalRange, cx and cy in
  // kPrincipalPointRange, the other matrix entries exactly 0 (and 1), every
  // distortion coefficient in kDistortionRange, rms_px in kRmsRange. `name`
  // ("camera", "projector") starts each message's field.
  core::Status Check(std::string_view name) const;
};

// One pose of the board: its corners in the camera and in the projector, the
// same corners in the same order (BoardSpec::ObjectPoints()). A corner that is
// NaN in either list (e.g. a projector corner FindProjectorCorners did not
// find) is left out of this pose.
struct PoseObservation {
  std::vector<cv::Point2f> camera, projector;
};

struct CalibrationOptions {
  int min_poses = 3;   // fewer usable poses fail; in kPosesRange
  int max_poses = 64;  // more poses are refused (cost); in [min_poses, 1000]
  bool fix_k3 = true;  // k3 stays 0: with a board at one distance it only fits noise
  bool fix_tangential = false;  // p1 = p2 = 0
  // stereoCalibrate refines both devices' intrinsics with R and T
  // (CALIB_USE_INTRINSIC_GUESS) instead of keeping calibrateCamera's
  // (CALIB_FIX_INTRINSIC). Refining fits one rigid board pose per view, seen
  // by both devices, instead of one per device, which halves the unknowns per
  // pose. Measured (tests/scan/calibration_test.cc,
  // StereoRefinementVersusFixed, mean of 5 draws, projector corners with 0.2
  // px noise): projector focal error 0.13% refined vs 0.26% fixed, baseline
  // 0.05 vs 0.09 mm, R 0.14 vs 0.37 degrees; with 0.05 px noise the same
  // halving. docs/calibration.md has the table.
  bool refine_intrinsics_in_stereo = true;
  // A pose whose reprojection RMS exceeds this in either device (alone or in
  // the stereo fit) is dropped, worst first, one at a time; in kMaxPoseRmsRange.
  // A board that moved 20 mm between the lit image and the patterns gives 2 px
  // in the stereo fit; one that moved 5 mm only 0.6 px (and costs 3.4 mm of
  // baseline): about 3 x a clean session's stereo RMS catches it.
  double max_pose_rms_px = 1.0;

  core::Status Check() const;
};

// What became of one pose, in the order they were given.
struct PoseReport {
  int corners = 0;  // corner pairs this pose offered (finite in both devices)
  // Reprojection RMS (pixels): for a used pose, in the final stereo fit; for a
  // dropped one, in the fit that dropped it; NaN when never fitted (too few
  // corners).
  double camera_rms_px = std::numeric_limits<double>::quiet_NaN();
  double projector_rms_px = std::numeric_limits<double>::quiet_NaN();
  bool used = false;
  std::string dropped_because;  // empty when used
};

struct Calibration {
  BoardSpec board;
  DeviceIntrinsics camera, projector;
  cv::Matx33d R = cv::Matx33d::eye();  // X_p = R X_c + T
  cv::Vec3d T{0, 0, 0};                // metres
  double stereo_rms_px = 0.0;          // stereoCalibrate's RMS over both devices
  std::vector<PoseReport> poses;
  int poses_used = 0;
  int corners_used = 0;  // corner pairs over the used poses

  double baseline_m() const;
  // Everything a user of a calibration relies on: the board, each device
  // (DeviceIntrinsics::Check), R a rotation (kRotationTolerance), each of T in
  // kTranslationRange with |T| > 0, stereo_rms_px and every pose's RMS in
  // kRmsRange (or NaN for a pose never fitted), dropped_because empty exactly
  // for used poses, poses_used and corners_used the counts over `poses`. A
  // calibration with no poses passes: one made from a known geometry (the
  // virtual rig's scene file) is as usable as a fitted one.
  core::Status Check() const;
};

// Calibrates the camera (image `camera_size`) and the projector (its N x R
// frame, `projector_size`) from the poses. Errors: INVALID_ARGUMENT for bad
// options, board or sizes, more than max_poses poses, or a pose whose lists
// do not hold board.corner_count() points each; FAILED_PRECONDITION when
// fewer than min_poses poses remain usable (the message says why each was
// dropped) or OpenCV's fit fails. A pose with fewer than half the board's
// corners in both devices is dropped before fitting.
core::StatusOr<Calibration> Calibrate(const std::vector<PoseObservation>& poses, const BoardSpec& board,
                                      cv::Size camera_size, cv::Size projector_size,
                                      const CalibrationOptions& options = {});

// ---- the interactive loop: does a new pose help? -------------------------

struct PoseContributionOptions {
  // A candidate "adds nothing" when its board normal is within same_tilt_deg
  // of an earlier pose's AND its board adds less than min_new_area of the
  // camera image AND of the projector image to the area the earlier boards
  // cover. Either a new tilt (which constrains the focal lengths) or new image
  // area (which constrains the distortion and the principal point) is worth a
  // pose; a pose offering neither leaves the fit as it was.
  double same_tilt_deg = 5.0;   // in kSameTiltRange
  double min_new_area = 0.05;   // in kMinNewAreaRange

  core::Status Check() const;
};

struct PoseContribution {
  int corners = 0;  // the candidate's corner pairs (finite in both devices)
  // The candidate's reprojection RMS (pixels) in a calibration of each device
  // over the earlier poses and the candidate; NaN with fewer than three poses
  // in all (or when that fit fails).
  double camera_rms_px = std::numeric_limits<double>::quiet_NaN();
  double projector_rms_px = std::numeric_limits<double>::quiet_NaN();
  // Fraction of each image covered by the union of every pose's board (the
  // convex hull of its corners), candidate included.
  double camera_coverage = 0.0, projector_coverage = 0.0;
  // Fraction of each image the candidate's board covers and no earlier one does.
  double camera_new_area = 0.0, projector_new_area = 0.0;
  // Angle (degrees) between the candidate's board normal and the nearest
  // earlier pose's, in the camera frame; NaN for the first pose.
  double nearest_tilt_deg = std::numeric_limits<double>::quiet_NaN();
  bool adds_nothing = false;
  std::string why;  // one line: why it adds something, or nothing
};

// Errors: INVALID_ARGUMENT as for Calibrate (sizes, corner counts, options),
// and for a candidate with fewer than half the board's corners.
core::StatusOr<PoseContribution> AssessPose(const std::vector<PoseObservation>& earlier,
                                            const PoseObservation& candidate, const BoardSpec& board,
                                            cv::Size camera_size, cv::Size projector_size,
                                            const PoseContributionOptions& options = {});

}  // namespace sltune::scan
