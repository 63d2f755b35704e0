// The chessboard's inner corners in a fully lit camera image
// (cv::findChessboardCornersSB), the first step of every calibration pose.
#pragma once

#include <vector>

#include <opencv2/core/mat.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/board.h"
#include "sltune/scan/limits.h"

namespace sltune::scan {

// The board's corner_count() corners of `image` in ObjectPoints() order, with
// sub-pixel positions (pixel (0, 0)'s centre at (0, 0), OpenCV's convention).
// `image`: one channel, CV_8U, or CV_32F with values in [0, 1] (clamped, then
// scaled to 8 bits: the detector takes 8-bit images only). Errors:
// INVALID_ARGUMENT for a bad board, an empty, multi-channel or other-typed
// image or one whose sides are outside kDeviceSideRange; NOT_FOUND when the whole board is not
// found (the message says how many corners were expected).
//
// Flags: CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY. Measured on 640 x 480
// boards rendered with 4 x 4 supersampling, 1% noise, 8 bits, facing and
// tilted 20-35 degrees (tests/scan/camera_corners_test.cc,
// DetectorFlagsCostAndGain): ACCURACY (the detector upsamples the image)
// brings the corner error from 0.079 to 0.056 px rms (worst 0.40 to 0.28 px)
// for 5-7 x the time (about 90 to 500-650 ms per image on this 2-core
// machine): calibration takes a few dozen images, so accuracy wins.
// NORMALIZE_IMAGE (histogram equalisation) made it worse (0.11 px rms) on
// these well-exposed images, and the fully lit image is exposed for the
// board; EXHAUSTIVE cost nothing measurable when the board is found at the
// first try and finds boards the quick search misses. Facing boards come out
// at 0.02 px rms, 0.05 px worst; tilted ones at 0.04-0.10 px rms, up to 0.29 px
// worst (the detector's corner model is symmetric, perspective skews it).
// Then each corner is refined by fitting a model of the image around it (an
// X-junction through a local affine map under a linear light gradient): on
// the same boards facing ones come out exact and tilted ones at 0.006-0.08 px
// RMS; on the virtual rig's calibration poses it removes SB's per-pose bias
// of up to 0.04 px, which had put both focal lengths 0.05% long
// (docs/calibration.md, "Corner bias"). Clipped pixels are censored, but a
// lit image that clips the board still costs accuracy: expose below full scale.
core::StatusOr<std::vector<cv::Point2f>> FindBoardCorners(const cv::Mat& image, const BoardSpec& board);

}  // namespace sltune::scan
