#include "sltune/scan/camera_corners.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <algorithm>
#include <string>

#include "corner_model.h"
#include "sltune/core/range_check.h"

namespace sltune::scan {

namespace {

constexpr int kBoardDetectorFlags = cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY;

std::string SizeText(const cv::Mat& image) { return std::to_string(image.cols) + " x " + std::to_string(image.rows); }

// The detector again on the board alone, enlarged kEnlargement times
// (bilinear, from the full-precision image): on tilted boards at this
// camera's resolution SB's corners are biased by up to 0.45 px (its saddle
// fit spans few pixels), and the bias is systematic (it scales with the
// board's slant and the lens blur), so it moves the focal lengths; measured
// on sim:calib_real (tests/devices/calibration_sim_test.cc): projector fx
// -0.54% at 1x, +0.01% enlarged (camera fx -0.35% and +0.02%).
constexpr int kEnlargement = 2;
constexpr int kEnlargementMarginPx = 12;

core::StatusOr<std::vector<cv::Point2f>> RefineOnEnlargedBoard(const cv::Mat& image, const BoardSpec& board,
                                                               const std::vector<cv::Point2f>& corners) {
  cv::Rect box = cv::boundingRect(corners);
  box.x -= kEnlargementMarginPx;
  box.y -= kEnlargementMarginPx;
  box.width += 2 * kEnlargementMarginPx;
  box.height += 2 * kEnlargementMarginPx;
  box &= cv::Rect(0, 0, image.cols, image.rows);
  cv::Mat source;
  if (image.type() == CV_32FC1) {
    source = image(box);
  } else {
    image(box).convertTo(source, CV_32F, 1.0 / 255.0);
  }
  cv::Mat enlarged, grey;
  cv::resize(source, enlarged, cv::Size(), kEnlargement, kEnlargement, cv::INTER_LINEAR);
  enlarged.convertTo(grey, CV_8U, 255.0);
  std::vector<cv::Point2f> fine;
  bool found = false;
  try {
    found = cv::findChessboardCornersSB(grey, board.pattern_size(), fine, kBoardDetectorFlags);
  } catch (const cv::Exception& e) {
    return core::Internal(std::string("findChessboardCornersSB failed: ") + e.what());
  }
  if (!found || fine.size() != corners.size()) return corners;  // keep the 1x corners
  // Back to the image's pixels: an enlarged pixel centre d lies at
  // (d + 0.5) / k - 0.5 in the crop (OpenCV's resize, centres at integers).
  std::vector<cv::Point2f> out(fine.size());
  for (std::size_t i = 0; i < fine.size(); ++i) {
    out[i].x = (fine[i].x + 0.5f) / kEnlargement - 0.5f + static_cast<float>(box.x);
    out[i].y = (fine[i].y + 0.5f) / kEnlargement - 0.5f + static_cast<float>(box.y);
  }
  // The same board in the same order: the first corner stays where it was.
  if (cv::norm(out.front() - corners.front()) > cv::norm(out.back() - corners.front())) std::reverse(out.begin(), out.end());
  return out;
}

}  // namespace

core::StatusOr<std::vector<cv::Point2f>> FindBoardCorners(const cv::Mat& image, const BoardSpec& board) {
  SLTUNE_RETURN_IF_ERROR(board.Check());
  if (image.empty()) return core::InvalidArgument("image is empty");
  if (image.type() != CV_8UC1 && image.type() != CV_32FC1)
    return core::InvalidArgument("image must have one channel of type CV_8U or CV_32F, got type " +
                                 std::to_string(image.type()));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("image width", image.cols, kDeviceSideRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("image height", image.rows, kDeviceSideRange));

  cv::Mat grey;
  if (image.type() == CV_32FC1) {
    // convertTo saturates, so values outside [0, 1] clamp; NaN becomes 0.
    image.convertTo(grey, CV_8U, 255.0);
  } else {
    grey = image;
  }
  std::vector<cv::Point2f> corners;
  bool found = false;
  try {
    found = cv::findChessboardCornersSB(grey, board.pattern_size(), corners, kBoardDetectorFlags);
  } catch (const cv::Exception& e) {
    return core::Internal(std::string("findChessboardCornersSB failed: ") + e.what());
  }
  if (found && static_cast<int>(corners.size()) == board.corner_count()) {
    auto refined = RefineOnEnlargedBoard(image, board, corners);
    if (!refined.ok()) return refined.status();
    corners = std::move(*refined);
    // SB's corners start the fit of each corner's model (corner_model.h),
    // which removes their tilt- and light-dependent bias.
    cv::Mat values;
    if (image.type() == CV_32FC1) {
      values = image;
    } else {
      image.convertTo(values, CV_32F, 1.0 / 255.0);
    }
    internal::RefineCornersByModel(values, board, corners);
  }
  if (!found || static_cast<int>(corners.size()) != board.corner_count()) {
    return core::NotFound("no " + std::to_string(board.inner_columns) + " x " + std::to_string(board.inner_rows) +
                          " chessboard (" + std::to_string(board.corner_count()) +
                          " inner corners expected) found in the " + SizeText(image) +
                          " image: the whole board, with its white border, must be in view");
  }
  return corners;
}

}  // namespace sltune::scan
