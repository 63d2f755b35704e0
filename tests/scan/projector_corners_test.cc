// FindProjectorCorners on synthetic decoded maps: each camera pixel's (u, v)
// by ray / board-plane intersection and projection into the projector, with
// decoding noise, holes and a few wild values.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "sltune/scan/projector_corners.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace projector_corners_test {

using testing::Maps;

// Holes (undecoded discs), dropouts and wild values (mis-decoded pixels).
void Damage(Maps* maps, int holes, double dropout, double wild, testing::Gaussian& noise) {
  for (int h = 0; h < holes; ++h) {
    const cv::Point centre(static_cast<int>(noise.Uniform() * maps->columns.cols),
                           static_cast<int>(noise.Uniform() * maps->columns.rows));
    const int radius = 2 + static_cast<int>(noise.Uniform() * 6);
    cv::circle(maps->columns, centre, radius, cv::Scalar(NAN), cv::FILLED);
    cv::circle(maps->rows, centre, radius, cv::Scalar(NAN), cv::FILLED);
  }
  for (int y = 0; y < maps->columns.rows; ++y) {
    for (int x = 0; x < maps->columns.cols; ++x) {
      const double draw = noise.Uniform();
      if (draw < dropout) {
        maps->columns.at<float>(y, x) = NAN;
      } else if (draw < dropout + wild) {
        maps->columns.at<float>(y, x) = static_cast<float>(noise.Uniform() * 1023);
        maps->rows.at<float>(y, x) = static_cast<float>(noise.Uniform() * 767);
      }
    }
  }
}

TEST(ScanProjectorCorners, LocalHomographiesFindTheCornersToAFractionOfAPixel) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  testing::Gaussian noise(2024);
  double worst = 0.0, squared = 0.0;
  long long count = 0, pixels = 0, inliers = 0;
  double residual = 0.0, milliseconds = 0.0;
  for (const testing::BoardPose& pose : testing::TenBoardPoses(board)) {
    Maps maps = testing::DecodedBoardMaps(rig, board, pose, 0.05, noise);
    Damage(&maps, 40, 0.02, 0.01, noise);
    const auto corners3d = testing::CornersInCamera(board, pose);
    const auto camera_corners = testing::ProjectIntoCamera(rig, corners3d);
    const auto truth = testing::ProjectIntoProjector(rig, corners3d);
    const auto start = std::chrono::steady_clock::now();
    const auto found = FindProjectorCorners(camera_corners, maps.columns, maps.rows);
    milliseconds += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(found.ok()) << found.status().ToString();
    ASSERT_EQ(found->found, board.corner_count());
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const double error = std::hypot(found->points[i].x - truth[i].x, found->points[i].y - truth[i].y);
      worst = std::max(worst, error);
      squared += error * error;
      ++count;
      pixels += found->reports[i].pixels_used;
      inliers += found->reports[i].inliers;
      residual += found->reports[i].residual_px;
      EXPECT_TRUE(found->reports[i].failure.empty());
    }
  }
  std::printf("projector corners over %lld corners: worst %.4f px, rms %.4f px; mean %.0f decoded pixels per window, "
              "%.1f%% inliers, mean fit residual %.4f px; %.2f ms per corner\n",
              count, worst, std::sqrt(squared / count), static_cast<double>(pixels) / count,
              100.0 * inliers / pixels, residual / count, milliseconds / count);
  EXPECT_LT(worst, 0.05);
}

TEST(ScanProjectorCorners, ACornerInAHoleFailsAndSaysSo) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  testing::Gaussian noise(5);
  const testing::BoardPose pose = testing::TenBoardPoses(board)[0];
  Maps maps = testing::DecodedBoardMaps(rig, board, pose, 0.05, noise);
  const auto corners3d = testing::CornersInCamera(board, pose);
  auto camera_corners = testing::ProjectIntoCamera(rig, corners3d);
  const cv::Point hole(static_cast<int>(std::lround(camera_corners[10].x)), static_cast<int>(std::lround(camera_corners[10].y)));
  cv::circle(maps.columns, hole, 30, cv::Scalar(NAN), cv::FILLED);  // the whole 41 x 41 window
  camera_corners[20] = cv::Point2f(-5.0f, 3.0f);  // outside the image
  const auto found = FindProjectorCorners(camera_corners, maps.columns, maps.rows);
  ASSERT_TRUE(found.ok()) << found.status().ToString();
  EXPECT_EQ(found->found, board.corner_count() - 2);
  EXPECT_FALSE(found->reports[10].found);
  EXPECT_TRUE(std::isnan(found->points[10].x));
  EXPECT_NE(found->reports[10].failure.find("decoded pixels in its window, min_pixels = 50"), std::string::npos)
      << found->reports[10].failure;
  EXPECT_LT(found->reports[10].pixels_used, 50);
  EXPECT_EQ(found->reports[20].failure, "the camera corner is not inside the image");
  EXPECT_TRUE(found->reports[11].found);
}

TEST(ScanProjectorCorners, RefusesBadInput) {
  const cv::Mat map(480, 640, CV_32F, cv::Scalar(NAN));
  const std::vector<cv::Point2f> corners = {{100, 100}};
  EXPECT_EQ(FindProjectorCorners({}, map, map).status().message(), "camera_corners is empty");
  EXPECT_EQ(FindProjectorCorners(corners, cv::Mat(480, 640, CV_64F), map).status().message(),
            "column_map must be a non-empty CV_32FC1 image");
  EXPECT_EQ(FindProjectorCorners(corners, map, cv::Mat(480, 639, CV_32F)).status().message(),
            "column_map (640 x 480) and row_map (639 x 480) must have the same size");
  ProjectorCornerOptions options;
  options.window_half_px = 1;
  EXPECT_EQ(FindProjectorCorners(corners, map, map, options).status().message(), "window_half_px must be in [2, 200], got 1");
  options = {};
  options.min_pixels = 4;
  EXPECT_EQ(options.Check().message(), "min_pixels must be in [8, 1000000], got 4");
  options = {};
  options.ransac_px = NAN;
  EXPECT_EQ(options.Check().message(), "ransac_px must be in (0, 100], got nan");
  // All undecoded: the corner fails, the call does not.
  const auto found = FindProjectorCorners(corners, map, map);
  ASSERT_TRUE(found.ok());
  EXPECT_EQ(found->found, 0);
  EXPECT_EQ(found->reports[0].pixels_used, 0);
}

}  // namespace projector_corners_test
}  // namespace sltune::scan
