// The calibration target: a planar chessboard, described by its inner corners.
//
// Why a chessboard and not ChArUco: it needs no marker dictionary (nothing to
// agree on with whoever prints the board), only OpenCV's core calib3d (no
// aruco/objdetect module), and findChessboardCornersSB locates its corners to
// sub-pixel precision directly. The cost is that the whole board must be seen
// in every pose: a ChArUco board can be partly out of view, so it reaches the
// image corners more easily, where distortion is measured best.
#pragma once

#include <vector>

#include <opencv2/core/types.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/limits.h"

namespace sltune::scan {

struct BoardSpec {
  int inner_columns = 9;  // inner corners along a row (the board's x axis)
  int inner_rows = 6;     // inner corners along a column (its y axis)
  double square_m = 0.03;

  // Each count in kBoardInnerCornersRange, one odd and one even (a board with
  // both odd or both even is symmetric under a half turn, so the detector's
  // corner order could flip between poses); square_m in kBoardSquareRange.
  core::Status Check() const;

  int corner_count() const { return inner_columns * inner_rows; }
  // Corners on the board plane z = 0, in metres, row by row (x fastest): the
  // order in which findChessboardCornersSB returns them, first corner at the
  // origin. The detector picks the first corner from the squares' colours
  // (the board is not symmetric under a half turn), so every pose orders its
  // corners alike: with squares (i, j) between corners (i, j) and (i + 1,
  // j + 1) black where i + j is odd (the corner squares of the first short
  // side white), they come in exactly this order
  // (tests/scan/camera_corners_test.cc renders such a board).
  std::vector<cv::Point3f> ObjectPoints() const;
  cv::Size pattern_size() const { return {inner_columns, inner_rows}; }
};

}  // namespace sltune::scan
