// Every limit of the scan library, each in one named constant: the options'
// Check() functions, the calibration file's reader (calibration_json.h) and
// the encoders check against these, with core::CheckInRange's one message
// format ("FIELD must be in RANGE, got VALUE").
#pragma once

#include "sltune/core/limits.h"

namespace sltune::scan {

// ---- the board (board.h) ---------------------------------------------------
// Inner corners per row and per column. Three is findChessboardCornersSB's
// minimum; 64 keeps a pose's corner list and its homographies small.
inline constexpr core::IntRange kBoardInnerCornersRange{3, 64};
// Edge of one square (m): from a 0.1 mm micro-target to a 1 m wall board.
inline constexpr core::RealRange kBoardSquareRange = core::Closed(1e-4, 1.0);

// ---- images and devices ----------------------------------------------------
// Width and height of a camera image, a projector frame, a depth map.
inline constexpr core::IntRange kDeviceSideRange{16, 16384};

// ---- projector corners (projector_corners.h) -------------------------------
inline constexpr core::IntRange kWindowHalfPxRange{2, 200};
inline constexpr core::IntRange kMinWindowPixelsRange{8, 1000000};
inline constexpr core::RealRange kRansacPxRange = core::OpenClosed(0, 100);

// ---- calibration (calibration.h, calibration_json.h) -----------------------
inline constexpr core::RealRange kFocalRange = core::OpenClosed(0, 1e6);          // fx, fy (pixels)
inline constexpr core::RealRange kPrincipalPointRange = core::Closed(-1e6, 1e6);  // cx, cy (pixels)
inline constexpr core::RealRange kDistortionRange = core::Closed(-1e4, 1e4);      // each coefficient
inline constexpr core::RealRange kTranslationRange = core::Closed(-1e3, 1e3);     // each of T (m)
inline constexpr core::RealRange kRmsRange = core::Closed(0, 1e6);                // any RMS (pixels)
// R must be a rotation: every entry of R^T R - I, and det R - 1, at most this.
inline constexpr double kRotationTolerance = 1e-6;
inline constexpr core::IntRange kPosesRange{3, 1000};  // min_poses; max_poses in [min_poses, 1000]
inline constexpr core::RealRange kMaxPoseRmsRange = core::OpenClosed(0, 1e3);
// The interactive loop's rule (PoseContributionOptions).
inline constexpr core::RealRange kSameTiltRange = core::Closed(0, 90);   // degrees
inline constexpr core::RealRange kMinNewAreaRange = core::Closed(0, 1);  // fraction of an image

// ---- poses from outside (pose_plausibility.h) -----------------------------
// A view of the board: its homography's RMS residual at most this fraction of
// the corners' RMS spread about their centroid. Lens distortion is what a
// homography cannot fit: measured at most 0.0093 (a board over half a 640 x
// 480 camera with k1 = -0.3; 0.0058 with calibration_test's k1 = -0.12);
// random corners miss by 0.98 (tests/scan/pose_plausibility_test.cc).
inline constexpr double kMaxBoardFitResidual = 0.03;
// A board seen smaller than this (RMS spread of its corners, pixels) is no
// detection: findChessboardCornersSB needs several pixels per square.
inline constexpr double kMinBoardSpreadPx = 1.0;
// Two poses whose camera corners are within this RMS (pixels) are one pose.
inline constexpr double kDuplicatePosePx = 1.0;
// One rig: each pose's Sampson distance to the poses' common epipolar geometry
// (RMS, pixels) at most this fraction of the larger image's diagonal. On the
// virtual rig (1280 px): 0.33 px with 0.2 px noise, 2.5 px with camera k1 =
// -0.3; one pose's projector corners from a projector 0.27 m away: 11 px.
inline constexpr double kMaxEpipolarResidual = 0.005;

// ---- triangulation (triangulation.h) ---------------------------------------
inline constexpr core::RealRange kMinCosIncidenceRange = core::Closed(0, 1);
inline constexpr core::IntRange kNewtonStepsRange{0, 20};
inline constexpr core::RealRange kDepthRange = core::Closed(0, 1e4);  // min_depth_m, max_depth_m (m)

// ---- outputs (scan_outputs.h) ----------------------------------------------
// A 16-bit depth PNG holds whole millimetres in [1, 65535] (0 = no value).
inline constexpr double kMaxPngDepthM = 65.535;
inline constexpr core::IntRange kPreviewSideRange{16, 8192};

}  // namespace sltune::scan
