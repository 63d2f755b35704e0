#include "sltune/scan/projector_corners.h"

#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "sltune/core/range_check.h"

namespace sltune::scan {

core::Status ProjectorCornerOptions::Check() const {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("window_half_px", window_half_px, kWindowHalfPxRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("min_pixels", min_pixels, kMinWindowPixelsRange));
  return core::CheckInRange("ransac_px", ransac_px, kRansacPxRange);
}

namespace {

// The local homography of one corner, or the reason there is none.
ProjectorCornerReport FitCornerHomography(const cv::Point2f& corner, const cv::Mat& column_map,
                                          const cv::Mat& row_map, const ProjectorCornerOptions& options,
                                          cv::Point2f* projector_corner) {
  ProjectorCornerReport report;
  if (!std::isfinite(corner.x) || !std::isfinite(corner.y) || corner.x < -0.5f || corner.y < -0.5f ||
      corner.x > column_map.cols - 0.5f || corner.y > column_map.rows - 0.5f) {
    report.failure = "the camera corner is not inside the image";
    return report;
  }
  const int centre_x = static_cast<int>(std::lround(corner.x));
  const int centre_y = static_cast<int>(std::lround(corner.y));
  const int h = options.window_half_px;
  std::vector<cv::Point2d> camera_pixels, projector_pixels;
  camera_pixels.reserve(static_cast<std::size_t>((2 * h + 1) * (2 * h + 1)));
  projector_pixels.reserve(camera_pixels.capacity());
  for (int y = std::max(0, centre_y - h); y <= std::min(column_map.rows - 1, centre_y + h); ++y) {
    const float* columns = column_map.ptr<float>(y);
    const float* rows = row_map.ptr<float>(y);
    for (int x = std::max(0, centre_x - h); x <= std::min(column_map.cols - 1, centre_x + h); ++x) {
      if (!std::isfinite(columns[x]) || !std::isfinite(rows[x])) continue;
      camera_pixels.emplace_back(x, y);
      projector_pixels.emplace_back(columns[x], rows[x]);
    }
  }
  report.pixels_used = static_cast<int>(camera_pixels.size());
  if (report.pixels_used < options.min_pixels) {
    report.failure = "only " + std::to_string(report.pixels_used) + " decoded pixels in its window, min_pixels = " +
                     std::to_string(options.min_pixels);
    return report;
  }
  cv::Mat inlier_mask;
  cv::Mat homography;
  try {
    homography = cv::findHomography(camera_pixels, projector_pixels, cv::RANSAC, options.ransac_px, inlier_mask,
                                    /*maxIters=*/2000, /*confidence=*/0.999);
  } catch (const cv::Exception& e) {
    report.failure = std::string("findHomography failed: ") + e.what();
    return report;
  }
  if (homography.empty() || homography.type() != CV_64F) {
    report.failure = "no homography fits the decoded pixels (degenerate window)";
    return report;
  }
  const cv::Matx33d fit(homography);
  double squared_error_sum = 0.0;
  for (std::size_t i = 0; i < camera_pixels.size(); ++i) {
    if (!inlier_mask.at<uchar>(static_cast<int>(i))) continue;
    const cv::Vec3d mapped = fit * cv::Vec3d(camera_pixels[i].x, camera_pixels[i].y, 1.0);
    const double du = mapped[0] / mapped[2] - projector_pixels[i].x;
    const double dv = mapped[1] / mapped[2] - projector_pixels[i].y;
    squared_error_sum += du * du + dv * dv;
    ++report.inliers;
  }
  // Four points always fit; below eight the fit averages nothing.
  if (report.inliers < 8) {
    report.failure = "only " + std::to_string(report.inliers) + " of " + std::to_string(report.pixels_used) +
                     " decoded pixels agree on a homography within ransac_px";
    return report;
  }
  report.residual_px = std::sqrt(squared_error_sum / report.inliers);
  const cv::Vec3d mapped = fit * cv::Vec3d(corner.x, corner.y, 1.0);
  if (!(std::abs(mapped[2]) > 1e-12)) {
    report.failure = "the homography maps the corner to infinity";
    return report;
  }
  *projector_corner = cv::Point2f(static_cast<float>(mapped[0] / mapped[2]), static_cast<float>(mapped[1] / mapped[2]));
  report.found = true;
  return report;
}

}  // namespace

core::StatusOr<ProjectorCorners> FindProjectorCorners(const std::vector<cv::Point2f>& camera_corners,
                                                      const cv::Mat& column_map, const cv::Mat& row_map,
                                                      const ProjectorCornerOptions& options) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  if (camera_corners.empty()) return core::InvalidArgument("camera_corners is empty");
  if (column_map.empty() || column_map.type() != CV_32FC1)
    return core::InvalidArgument("column_map must be a non-empty CV_32FC1 image");
  if (row_map.empty() || row_map.type() != CV_32FC1)
    return core::InvalidArgument("row_map must be a non-empty CV_32FC1 image");
  if (column_map.size() != row_map.size()) {
    return core::InvalidArgument("column_map (" + std::to_string(column_map.cols) + " x " +
                                 std::to_string(column_map.rows) + ") and row_map (" + std::to_string(row_map.cols) +
                                 " x " + std::to_string(row_map.rows) + ") must have the same size");
  }
  ProjectorCorners result;
  result.points.assign(camera_corners.size(), cv::Point2f(std::numeric_limits<float>::quiet_NaN(),
                                                          std::numeric_limits<float>::quiet_NaN()));
  result.reports.reserve(camera_corners.size());
  for (std::size_t i = 0; i < camera_corners.size(); ++i) {
    result.reports.push_back(FitCornerHomography(camera_corners[i], column_map, row_map, options, &result.points[i]));
    if (result.reports.back().found) ++result.found;
  }
  return result;
}

}  // namespace sltune::scan
