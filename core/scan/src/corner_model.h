// The last step of FindBoardCorners (internal): each inner corner refined by
// fitting a model of the image around it, an X-junction seen through a local
// affine map under a linear illumination gradient:
//
//   I(p) = a + b.u + (k + m.u) E(n1.u / s1) E(n2.u / s2),   u = p - c,
//
// n1, n2 the two edges' unit normals (angles free), s1, s2 their blur widths
// (the print's edge and the lens), E = erf, a, b, k, m the lighting (12
// parameters, Levenberg-Marquardt). Why: a plane's chessboard under any
// homography is locally exactly this (lines stay lines; the lighting of a
// projector 1/d^2 away is smooth), so the fitted c carries no bias from tilt
// or light, while findChessboardCornersSB's symmetric corner model does:
// measured on sim:calib with unsaturated, area-sampled images, SB's corners
// are off by up to 0.04 px per pose in one direction (focal lengths +0.045%)
// and the model's by under 0.008 px (docs/calibration.md, "Corner bias").
// Saturated pixels are censored (they only say "at least full scale").
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "sltune/scan/board.h"

namespace sltune::scan::internal {

// What the refinement did over one board.
struct CornerModelReport {
  int refined = 0;  // corners moved to the model's fit
  int kept = 0;     // corners left where the detector put them (too few pixels, no convergence, a jump > 1 px)
};

// `image`: CV_32F, values in [0, 1] (1 = full scale), NaN = no value.
// `corners`: the detector's corners in ObjectPoints() order; refined in place.
CornerModelReport RefineCornersByModel(const cv::Mat& image, const BoardSpec& board,
                                       std::vector<cv::Point2f>& corners);

}  // namespace sltune::scan::internal
