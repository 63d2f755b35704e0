// BoardSpec, and FindBoardCorners on chessboard images rendered here: each
// pixel the mean of 4 x 4 samples of the board seen through the camera.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>

#include "sltune/scan/camera_corners.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace camera_corners_test {

constexpr float kBlack = 0.1f, kWhite = 0.85f, kBackground = 0.35f;

// The board's reflectance at board point (x, y): a checker of (columns + 1) x
// (rows + 1) squares whose inner corners are at (c s, r s), square (0, 0)
// (just right of and below the first corner) black, and a white border one
// square wide around it; the background outside.
float BoardShade(const BoardSpec& board, double x, double y) {
  const double s = board.square_m;
  if (x < -2 * s || x > (board.inner_columns + 1) * s || y < -2 * s || y > (board.inner_rows + 1) * s)
    return kBackground;
  if (x < -s || x > board.inner_columns * s || y < -s || y > board.inner_rows * s) return kWhite;
  const long long i = static_cast<long long>(std::floor(x / s)), j = static_cast<long long>(std::floor(y / s));
  return (i + j) % 2 != 0 ? kBlack : kWhite;
}

cv::Mat RenderBoard(const Calibration& rig, const BoardSpec& board, const testing::BoardPose& pose) {
  cv::Mat image(rig.camera.height, rig.camera.width, CV_32F);
  constexpr int kSamples = 4;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      double sum = 0.0;
      for (int sy = 0; sy < kSamples; ++sy) {
        for (int sx = 0; sx < kSamples; ++sx) {
          // Pixel (x, y) spans [x - 0.5, x + 0.5]: its centre is at (x, y).
          const double px = x - 0.5 + (sx + 0.5) / kSamples, py = y - 0.5 + (sy + 0.5) / kSamples;
          cv::Vec3d on_board, point;
          sum += testing::HitBoard(pose, testing::PinholeRay(rig.camera, px, py), &on_board, &point)
                     ? BoardShade(board, on_board[0], on_board[1])
                     : kBackground;
        }
      }
      image.at<float>(y, x) = static_cast<float>(sum / (kSamples * kSamples));
    }
  }
  return image;
}

// Boards facing the camera (turned at most 8 degrees in their plane), and
// boards tilted by 20-35 degrees (as calibration wants them) or turned 20,
// where the detector's error grows: a 10 degree tilt or a 20 degree turn
// already gives 0.18 px at worst.
std::vector<testing::BoardPose> FacingPoses(const BoardSpec& board) {
  return {testing::PoseAt(board, 0, 0, 0, {0.0, 0.0, 0.6}), testing::PoseAt(board, 0, 0, 8, {0.011, 0.007, 0.7}),
          testing::PoseAt(board, 0, 0, 0, {0.0, 0.0, 1.0}), testing::PoseAt(board, 0, 0, 0, {0.08, 0.06, 0.75})};
}
std::vector<testing::BoardPose> TiltedPoses(const BoardSpec& board) {
  return {testing::PoseAt(board, 20, -15, 5, {0.0, 0.0, 0.7}), testing::PoseAt(board, -30, 25, -10, {0.05, 0.03, 0.9}),
          testing::PoseAt(board, 10, 35, 20, {-0.06, -0.04, 0.6}), testing::PoseAt(board, 25, 0, 0, {0.0, 0.0, 0.65}),
          testing::PoseAt(board, 0, 0, -20, {0.08, 0.06, 0.75})};
}

struct CornerErrors {
  double rms = 0.0, worst = 0.0;
};

CornerErrors ErrorsOf(const std::vector<cv::Point2f>& found, const std::vector<cv::Point2f>& truth) {
  CornerErrors e;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const double error = std::hypot(found[i].x - truth[i].x, found[i].y - truth[i].y);
    e.worst = std::max(e.worst, error);
    e.rms += error * error;
  }
  e.rms = std::sqrt(e.rms / static_cast<double>(truth.size()));
  return e;
}

TEST(ScanBoard, CheckAndObjectPoints) {
  BoardSpec board;
  EXPECT_TRUE(board.Check().ok());
  const auto points = board.ObjectPoints();
  ASSERT_EQ(points.size(), 54u);
  EXPECT_EQ(points[1], cv::Point3f(0.03f, 0.0f, 0.0f));   // x fastest
  EXPECT_EQ(points[9], cv::Point3f(0.0f, 0.03f, 0.0f));
  board.inner_columns = 8;
  EXPECT_EQ(board.Check().message(),
            "board.inner_columns and board.inner_rows must be one odd and one even (a board symmetric under a half "
            "turn has no unique corner order), got 8 x 6");
  board = {};
  board.inner_rows = 2;
  EXPECT_EQ(board.Check().message(), "board.inner_rows must be in [3, 64], got 2");
  board = {};
  board.square_m = 0;
  EXPECT_EQ(board.Check().message(), "board.square_m must be in [1e-04, 1], got 0");
}

// Renders each pose, finds its corners in the float image and in its 8-bit
// copy, and checks both against the projected truth.
void ExpectCornersWithin(const std::vector<testing::BoardPose>& poses, double max_rms, double max_worst,
                         const char* what) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  for (const testing::BoardPose& pose : poses) {
    const cv::Mat image = RenderBoard(rig, board, pose);
    const auto truth = testing::ProjectIntoCamera(rig, testing::CornersInCamera(board, pose));
    cv::Mat bytes;
    image.convertTo(bytes, CV_8U, 255.0);
    for (const cv::Mat& input : {image, bytes}) {
      const auto found = FindBoardCorners(input, board);
      ASSERT_TRUE(found.ok()) << found.status().ToString();
      ASSERT_EQ(found->size(), truth.size());
      const CornerErrors e = ErrorsOf(*found, truth);
      std::printf("%s board at %.2f m (%s): corner error rms %.4f px, worst %.4f px\n", what, pose.translation[2],
                  input.type() == CV_32F ? "float" : "8-bit", e.rms, e.worst);
      EXPECT_LT(e.rms, max_rms);
      EXPECT_LT(e.worst, max_worst);
    }
  }
}

TEST(ScanCameraCorners, FindsAFacingBoardsCornersToATenthOfAPixel) {
  ExpectCornersWithin(FacingPoses(BoardSpec{}), 0.05, 0.1, "facing");
}

// Tilted or turned boards: the detector's error grows with the tilt (its
// corner model is symmetric, perspective skews the corners) and with the
// turn (its box-filter kernels come in a few directions); docs/calibration.md
// quotes these figures.
TEST(ScanCameraCorners, FindsATiltedBoardsCornersToAThirdOfAPixel) {
  ExpectCornersWithin(TiltedPoses(BoardSpec{}), 0.12, 0.35, "tilted");
}

// The measurement behind FindBoardCorners' flags (camera_corners.h): error
// and time of each flag set over the rendered poses, with camera noise
// (sigma 0.01 of full scale) and 8 bits.
TEST(ScanCameraCorners, DetectorFlagsCostAndGain) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  testing::Gaussian noise(77);
  std::vector<cv::Mat> images;
  std::vector<std::vector<cv::Point2f>> truths;
  const std::vector<testing::BoardPose> poses = {FacingPoses(board)[0], FacingPoses(board)[3], TiltedPoses(board)[1],
                                                 TiltedPoses(board)[2]};
  for (const testing::BoardPose& pose : poses) {
    cv::Mat image = RenderBoard(rig, board, pose);
    for (auto it = image.begin<float>(); it != image.end<float>(); ++it) *it += static_cast<float>(noise(0.01));
    image.convertTo(image, CV_8U, 255.0);
    images.push_back(image);
    truths.push_back(testing::ProjectIntoCamera(rig, testing::CornersInCamera(board, pose)));
  }
  const std::pair<int, const char*> flag_sets[] = {
      {0, "none"},
      {cv::CALIB_CB_NORMALIZE_IMAGE, "NORMALIZE"},
      {cv::CALIB_CB_EXHAUSTIVE, "EXHAUSTIVE"},
      {cv::CALIB_CB_ACCURACY, "ACCURACY"},
      {cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY, "EXHAUSTIVE|ACCURACY (ours)"},
      {cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY, "NORMALIZE|EXHAUSTIVE|ACCURACY"},
  };
  for (const auto& [flags, name] : flag_sets) {
    double worst = 0.0, squared = 0.0;
    int corners = 0, found_boards = 0;
    const auto start = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < images.size(); ++i) {
      std::vector<cv::Point2f> found;
      if (!cv::findChessboardCornersSB(images[i], board.pattern_size(), found, flags)) continue;
      ++found_boards;
      for (std::size_t k = 0; k < found.size(); ++k) {
        const double e = std::hypot(found[k].x - truths[i][k].x, found[k].y - truths[i][k].y);
        worst = std::max(worst, e);
        squared += e * e;
        ++corners;
      }
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    std::printf("findChessboardCornersSB %-30s found %d/%zu boards, rms %.4f px, worst %.4f px, %.1f ms per image\n",
                name, found_boards, images.size(), corners ? std::sqrt(squared / corners) : NAN, worst,
                ms / images.size());
    EXPECT_EQ(found_boards, static_cast<int>(images.size())) << name;
  }
}

TEST(ScanCameraCorners, NoBoardIsNotFoundAndSaysHowManyWereExpected) {
  const cv::Mat grey(480, 640, CV_32F, cv::Scalar(0.5));
  const auto found = FindBoardCorners(grey, BoardSpec{});
  ASSERT_FALSE(found.ok());
  EXPECT_EQ(found.status().code(), core::StatusCode::kNotFound);
  EXPECT_EQ(found.status().message(),
            "no 9 x 6 chessboard (54 inner corners expected) found in the 640 x 480 image: the whole board, with its "
            "white border, must be in view");
}

TEST(ScanCameraCorners, RefusesBadImages) {
  const BoardSpec board;
  EXPECT_EQ(FindBoardCorners(cv::Mat(), board).status().message(), "image is empty");
  EXPECT_EQ(FindBoardCorners(cv::Mat(0, 640, CV_8U), board).status().message(), "image is empty");
  EXPECT_EQ(FindBoardCorners(cv::Mat(480, 640, CV_8UC3), board).status().message(),
            "image must have one channel of type CV_8U or CV_32F, got type 16");
  EXPECT_EQ(FindBoardCorners(cv::Mat(8, 640, CV_8U), board).status().message(), "image height must be in [16, 16384], got 8");
  BoardSpec bad;
  bad.inner_columns = 100;
  EXPECT_EQ(FindBoardCorners(cv::Mat(480, 640, CV_8U), bad).status().message(),
            "board.inner_columns must be in [3, 64], got 100");
}

}  // namespace camera_corners_test
}  // namespace sltune::scan
