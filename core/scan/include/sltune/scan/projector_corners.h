// The chessboard's corners in projector coordinates, by Moreno and Taubin's
// local homographies (SCANNING.md, "Calibration", step 3): the camera sees the
// board, the decoded column and row maps say which projector pixel lit each
// camera pixel, and around each camera corner a homography from camera pixel
// to projector (u, v), fitted robustly to hundreds of decoded pixels, maps the
// corner into the projector. A plane seen by two pinholes is exactly a
// homography, and the fit averages the decoding noise of the whole window.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/limits.h"

namespace sltune::scan {

struct ProjectorCornerOptions {
  // The window is the (2 h + 1)^2 camera pixels centred on the corner's
  // nearest pixel. It should stay inside the board's plane: about one square.
  int window_half_px = 20;
  // A corner with fewer decoded pixels (both maps finite) in its window fails.
  int min_pixels = 50;
  // RANSAC's inlier threshold, the reprojection error in projector pixels.
  double ransac_px = 1.0;

  // window_half_px in kWindowHalfPxRange, min_pixels in kMinWindowPixelsRange,
  // ransac_px in kRansacPxRange.
  core::Status Check() const;
};

struct ProjectorCornerReport {
  bool found = false;
  int pixels_used = 0;        // decoded pixels in the window
  int inliers = 0;            // of those, RANSAC's inliers
  double residual_px = 0.0;   // RMS of the inliers' reprojection error (projector pixels)
  std::string failure;        // why the corner was not found (empty when found)
};

struct ProjectorCorners {
  // One per camera corner, in its order; NaN where the corner was not found.
  std::vector<cv::Point2f> points;
  std::vector<ProjectorCornerReport> reports;
  int found = 0;
};

// `column_map` and `row_map`: CV_32FC1, camera-sized, the decoded projector
// column u and row v of each camera pixel (NaN = undecoded). A corner that
// fails (not finite or outside the image, too few decoded pixels, a
// degenerate fit) is NaN in `points` and says why in its report; the call
// itself fails only on bad input (options, an empty corner list, maps of
// another type or of different sizes). Cost: one RANSAC homography per corner
// over (2 h + 1)^2 pixels: 0.5 ms at the defaults (measured,
// tests/scan/projector_corners_test.cc), 27 ms for a 9 x 6 board.
core::StatusOr<ProjectorCorners> FindProjectorCorners(const std::vector<cv::Point2f>& camera_corners,
                                                      const cv::Mat& column_map, const cv::Mat& row_map,
                                                      const ProjectorCornerOptions& options = {});

}  // namespace sltune::scan
