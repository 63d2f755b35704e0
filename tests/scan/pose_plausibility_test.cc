// CheckPosesPlausible (pose_plausibility.h) on the synthetic rig: real views
// pass, with noise and with strong lens distortion; made-up corners, a
// repeated pose, corners outside the image and a pose of another rig are
// refused naming the pose and the figure against its bound (issue 27).
#include "sltune/scan/pose_plausibility.h"

#include <gtest/gtest.h>

#include <string>

#include "synthetic_rig.h"

namespace sltune::scan {
namespace {

using testing::BoardPose;
using testing::CornersInCamera;
using testing::Gaussian;
using testing::ProjectIntoCamera;
using testing::ProjectIntoProjector;

const cv::Size kCamera(640, 480), kProjector(1024, 768);

std::vector<PoseObservation> ViewsOf(const Calibration& rig, const BoardSpec& board,
                                     const std::vector<BoardPose>& poses, double noise_px,
                                     std::uint64_t seed) {
  Gaussian noise(seed);
  std::vector<PoseObservation> views;
  for (const BoardPose& pose : poses) {
    const auto corners = CornersInCamera(board, pose);
    PoseObservation view{ProjectIntoCamera(rig, corners), ProjectIntoProjector(rig, corners)};
    for (auto* list : {&view.camera, &view.projector})
      for (cv::Point2f& p : *list) p += cv::Point2f(float(noise(noise_px)), float(noise(noise_px)));
    views.push_back(std::move(view));
  }
  return views;
}

core::Status Check(const std::vector<PoseObservation>& poses, const BoardSpec& board = {}) {
  return CheckPosesPlausible(poses, board, kCamera, kProjector, "prior_poses");
}

bool Says(const core::Status& status, const std::string& text) {
  return status.message().find(text) != std::string::npos;
}

TEST(PosePlausibility, RealViewsPassWithNoiseAndDistortion) {
  const BoardSpec board;
  Calibration rig = testing::VirtualRigCalibration();
  const auto poses = testing::TenBoardPoses(board);
  EXPECT_TRUE(Check(ViewsOf(rig, board, poses, 0.0, 1)).ok())
      << Check(ViewsOf(rig, board, poses, 0.0, 1)).ToString();
  EXPECT_TRUE(Check(ViewsOf(rig, board, poses, 0.2, 2)).ok());
  // calibration_test's distorted rig, and a stronger camera lens.
  rig.camera.distortion = {-0.12, 0.08, 0.0005, -0.0003, 0.0};
  rig.projector.distortion = {0.05, 0.0, 0.0, 0.0, 0.0};
  const core::Status distorted = Check(ViewsOf(rig, board, poses, 0.05, 3));
  EXPECT_TRUE(distorted.ok()) << distorted.ToString();
  rig.camera.distortion = {-0.3, 0.1, 0.0, 0.0, 0.0};
  const core::Status strong = Check(ViewsOf(rig, board, poses, 0.05, 4));
  EXPECT_TRUE(strong.ok()) << strong.ToString();
  // Two poses are enough for the epipolar check to run, and they pass.
  EXPECT_TRUE(
      Check({ViewsOf(rig, board, poses, 0.05, 5)[0], ViewsOf(rig, board, poses, 0.05, 5)[3]}).ok());
}

TEST(PosePlausibility, ABoardFillingAStronglyDistortedCameraPasses) {
  // 9 cm squares at 1.2 m fill most of the camera: distortion's largest homography residual.
  BoardSpec board;
  board.square_m = 0.09;
  Calibration rig = testing::VirtualRigCalibration();
  rig.camera.distortion = {-0.3, 0.1, 0.0, 0.0, 0.0};
  const std::vector<BoardPose> poses = {testing::PoseAt(board, 0, 0, 0, {0.0, 0.0, 1.2}),
                                        testing::PoseAt(board, 25, -20, 5, {0.0, 0.0, 1.3})};
  const core::Status status = Check(ViewsOf(rig, board, poses, 0.05, 6), board);
  EXPECT_TRUE(status.ok()) << status.ToString();
}

TEST(PosePlausibility, ThreeIdenticalPosesAreRefusedNamingTheRepeat) {
  const BoardSpec board;
  const auto view =
      ViewsOf(testing::VirtualRigCalibration(), board, testing::TenBoardPoses(board), 0.05, 7)[2];
  const core::Status status = Check({view, view, view});
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_TRUE(
      Says(status, "prior_poses[1] repeats prior_poses[0]: its camera corners are 0 px RMS"))
      << status.ToString();
  EXPECT_TRUE(Says(status, "less than 1 px")) << status.ToString();
}

TEST(PosePlausibility, MadeUpCornersAreNoViewOfTheBoard) {
  const BoardSpec board;
  Gaussian random(8);
  PoseObservation junk;
  for (int i = 0; i < board.corner_count(); ++i) {
    junk.camera.emplace_back(float(640 * random.Uniform() - 0.5),
                             float(480 * random.Uniform() - 0.5));
    junk.projector.emplace_back(float(1024 * random.Uniform() - 0.5),
                                float(768 * random.Uniform() - 0.5));
  }
  const core::Status status = Check({junk});
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Says(status, "prior_poses[0].camera: the corners are no view of the board"))
      << status.ToString();
  EXPECT_TRUE(Says(status, "RMS from the board's best homography, more than")) << status.ToString();

  // A good camera view with made-up projector corners.
  auto views =
      ViewsOf(testing::VirtualRigCalibration(), board, testing::TenBoardPoses(board), 0.05, 9);
  views[4].projector = junk.projector;
  const core::Status projector = Check(views);
  EXPECT_TRUE(Says(projector, "prior_poses[4].projector: the corners are no view of the board"))
      << projector.ToString();
}

TEST(PosePlausibility, CornersOutsideTheImageOrTooSmallABoardAreRefused) {
  const BoardSpec board;
  auto views =
      ViewsOf(testing::VirtualRigCalibration(), board, testing::TenBoardPoses(board), 0.0, 10);
  views[1].projector[5] = {1024.0f, 10.0f};
  EXPECT_TRUE(
      Says(Check(views),
           "prior_poses[1].projector: corner 5 = (1024, 10) is outside the 1024 x 768 image"))
      << Check(views).ToString();
  PoseObservation dot;
  dot.camera.assign(static_cast<std::size_t>(board.corner_count()), cv::Point2f(100, 100));
  dot.projector = views[0].projector;
  EXPECT_TRUE(
      Says(Check({dot}), "prior_poses[0].camera: the corners spread 0 px RMS, less than 1 px"))
      << Check({dot}).ToString();
}

TEST(PosePlausibility, APoseOfAnotherRigIsRefused) {
  const BoardSpec board;
  const Calibration rig = testing::VirtualRigCalibration();
  Calibration other = rig;  // the projector on the camera's other side, turned the other way
  other.R = testing::RotationY(-8.0);
  other.T = -(other.R * cv::Vec3d(-0.15, 0.02, 0.0));
  const auto poses = testing::TenBoardPoses(board);
  auto views = ViewsOf(rig, board, poses, 0.05, 11);
  views[3].projector = ViewsOf(other, board, poses, 0.05, 12)[3].projector;
  const core::Status status = Check(views);
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_TRUE(
      Says(status,
           "prior_poses[3]: its camera and projector corners are not in the rig's relative pose"))
      << status.ToString();
  EXPECT_TRUE(Says(
      status,
      "RMS from their epipolar geometry, more than 6.4 px (0.005 of the 1280 px image diagonal)"))
      << status.ToString();
}

}  // namespace
}  // namespace sltune::scan
