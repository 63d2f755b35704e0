// Calibrate and AssessPose on exact corner projections of the synthetic rig
// (tests/scan/synthetic_rig.h) with Gaussian corner noise.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>

#include "sltune/scan/calibration.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace calibration_test {

using testing::Gaussian;

bool Inside(const std::vector<cv::Point2f>& points, int width, int height) {
  for (const cv::Point2f& p : points)
    if (!(p.x >= 0 && p.y >= 0 && p.x <= width - 1 && p.y <= height - 1)) return false;
  return true;
}

std::vector<cv::Point2f> Noisy(std::vector<cv::Point2f> points, double sigma, Gaussian& noise) {
  for (cv::Point2f& p : points) {
    p.x += static_cast<float>(noise(sigma));
    p.y += static_cast<float>(noise(sigma));
  }
  return points;
}

PoseObservation Observe(const Calibration& rig, const BoardSpec& board, const testing::BoardPose& pose,
                        double camera_sigma, double projector_sigma, Gaussian& noise) {
  const std::vector<cv::Point3d> corners = testing::CornersInCamera(board, pose);
  return {Noisy(testing::ProjectIntoCamera(rig, corners), camera_sigma, noise),
          Noisy(testing::ProjectIntoProjector(rig, corners), projector_sigma, noise)};
}

std::vector<PoseObservation> ObserveAll(const Calibration& rig, const BoardSpec& board, double camera_sigma,
                                        double projector_sigma, std::uint64_t seed) {
  Gaussian noise(seed);
  std::vector<PoseObservation> observations;
  for (const testing::BoardPose& pose : testing::TenBoardPoses(board))
    observations.push_back(Observe(rig, board, pose, camera_sigma, projector_sigma, noise));
  return observations;
}

double RotationErrorDeg(const cv::Matx33d& a, const cv::Matx33d& b) {
  cv::Vec3d rvec;
  cv::Rodrigues(a.t() * b, rvec);
  return cv::norm(rvec) * 180.0 / std::numbers::pi;
}

struct Errors {
  double camera_f = 0, projector_f = 0;  // worst relative focal error of each device
  double camera_c = 0, projector_c = 0;  // worst principal point error (px)
  double baseline_mm = 0, t_mm = 0, rotation_deg = 0;
};

Errors ErrorsOf(const Calibration& fit, const Calibration& truth) {
  Errors e;
  e.camera_f = std::max(std::abs(fit.camera.fx() / truth.camera.fx() - 1), std::abs(fit.camera.fy() / truth.camera.fy() - 1));
  e.projector_f = std::max(std::abs(fit.projector.fx() / truth.projector.fx() - 1),
                           std::abs(fit.projector.fy() / truth.projector.fy() - 1));
  e.camera_c = std::max(std::abs(fit.camera.cx() - truth.camera.cx()), std::abs(fit.camera.cy() - truth.camera.cy()));
  e.projector_c = std::max(std::abs(fit.projector.cx() - truth.projector.cx()),
                           std::abs(fit.projector.cy() - truth.projector.cy()));
  e.baseline_mm = 1000.0 * std::abs(fit.baseline_m() - truth.baseline_m());
  e.t_mm = 1000.0 * cv::norm(fit.T - truth.T);
  e.rotation_deg = RotationErrorDeg(fit.R, truth.R);
  return e;
}

void Print(const char* what, const Errors& e, const Calibration& fit) {
  std::printf("%s: focal error camera %.4f%% projector %.4f%%, principal point camera %.3f px projector %.3f px, "
              "baseline %.4f mm, |dT| %.4f mm, R %.5f deg; rms camera %.4f projector %.4f stereo %.4f px\n",
              what, 100 * e.camera_f, 100 * e.projector_f, e.camera_c, e.projector_c, e.baseline_mm, e.t_mm,
              e.rotation_deg, fit.camera.rms_px, fit.projector.rms_px, fit.stereo_rms_px);
}

const cv::Size kCameraSize(640, 480);
const cv::Size kProjectorSize(1024, 768);

TEST(ScanCalibration, EveryCornerOfTheTenPosesIsInBothImages) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  int index = 0;
  for (const testing::BoardPose& pose : testing::TenBoardPoses(board)) {
    const auto corners = testing::CornersInCamera(board, pose);
    for (const cv::Point3d& c : corners) {
      EXPECT_GE(c.z, 0.5) << "pose " << index;
      EXPECT_LE(c.z, 1.15) << "pose " << index;
    }
    EXPECT_TRUE(Inside(testing::ProjectIntoCamera(rig, corners), 640, 480)) << "pose " << index;
    EXPECT_TRUE(Inside(testing::ProjectIntoProjector(rig, corners), 1024, 768)) << "pose " << index;
    ++index;
  }
}

TEST(ScanCalibration, RecoversTheVirtualRigFromNoisyCorners) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  const auto observations = ObserveAll(rig, board, 0.05, 0.05, 42);
  const auto fit = Calibrate(observations, board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  const Errors e = ErrorsOf(*fit, rig);
  Print("0.05 px noise", e, *fit);
  EXPECT_LT(e.camera_f, 0.002);
  EXPECT_LT(e.projector_f, 0.002);
  EXPECT_LT(e.baseline_mm, 0.5);
  EXPECT_LT(e.rotation_deg, 0.2);
  EXPECT_EQ(fit->poses_used, 10);
  EXPECT_EQ(fit->corners_used, 540);
  // RMS of a 2-D error with 0.05 px per axis is 0.05 * sqrt(2) = 0.071 px,
  // less the parameters' share of the degrees of freedom.
  EXPECT_NEAR(fit->camera.rms_px, 0.0707, 0.015);
  EXPECT_NEAR(fit->projector.rms_px, 0.0707, 0.015);
  EXPECT_NEAR(fit->stereo_rms_px, 0.0707, 0.015);
  for (const PoseReport& pose : fit->poses) {
    EXPECT_TRUE(pose.used);
    EXPECT_EQ(pose.corners, 54);
    EXPECT_LT(pose.camera_rms_px, 0.12);
    EXPECT_LT(pose.projector_rms_px, 0.12);
  }
  EXPECT_TRUE(fit->Check().ok());
}

TEST(ScanCalibration, RecoversDistortion) {
  Calibration rig = testing::VirtualRigCalibration();
  rig.camera.distortion = {-0.12, 0.08, 0.0005, -0.0003, 0.0};
  rig.projector.distortion = {0.05, 0.0, 0.0, 0.0, 0.0};
  const BoardSpec board;
  const auto fit = Calibrate(ObserveAll(rig, board, 0.05, 0.05, 7), board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  const Errors e = ErrorsOf(*fit, rig);
  Print("with distortion", e, *fit);
  std::printf("camera k1 %.5f k2 %.5f p1 %.6f p2 %.6f; projector k1 %.5f k2 %.5f\n", fit->camera.distortion[0],
              fit->camera.distortion[1], fit->camera.distortion[2], fit->camera.distortion[3],
              fit->projector.distortion[0], fit->projector.distortion[1]);
  EXPECT_LT(e.camera_f, 0.002);
  EXPECT_LT(e.projector_f, 0.002);
  EXPECT_LT(e.baseline_mm, 0.5);
  EXPECT_NEAR(fit->camera.distortion[0], -0.12, 0.01);
  EXPECT_NEAR(fit->projector.distortion[0], 0.05, 0.01);
  EXPECT_EQ(fit->camera.distortion[4], 0.0);  // fix_k3
}

// The measurement behind CalibrationOptions::refine_intrinsics_in_stereo:
// the same poses, fitted both ways, over several noise draws, with the
// projector's corners noisier than the camera's (as a decoded projector is).
TEST(ScanCalibration, StereoRefinementVersusFixed) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  for (const double projector_sigma : {0.05, 0.2}) {
    double sum_fixed[3] = {0, 0, 0}, sum_refined[3] = {0, 0, 0};
    const int draws = 5;
    for (int draw = 0; draw < draws; ++draw) {
      const auto observations = ObserveAll(rig, board, 0.05, projector_sigma, 100 + draw);
      CalibrationOptions fixed, refined;
      fixed.refine_intrinsics_in_stereo = false;
      refined.refine_intrinsics_in_stereo = true;
      const auto a = Calibrate(observations, board, kCameraSize, kProjectorSize, fixed);
      const auto b = Calibrate(observations, board, kCameraSize, kProjectorSize, refined);
      ASSERT_TRUE(a.ok() && b.ok());
      const Errors ea = ErrorsOf(*a, rig), eb = ErrorsOf(*b, rig);
      sum_fixed[0] += ea.projector_f;
      sum_fixed[1] += ea.baseline_mm;
      sum_fixed[2] += ea.rotation_deg;
      sum_refined[0] += eb.projector_f;
      sum_refined[1] += eb.baseline_mm;
      sum_refined[2] += eb.rotation_deg;
    }
    std::printf("projector noise %.2f px, mean of %d draws: fixed intrinsics: projector focal %.4f%%, baseline %.4f mm, "
                "R %.5f deg; refined: %.4f%%, %.4f mm, %.5f deg\n",
                projector_sigma, draws, 100 * sum_fixed[0] / draws, sum_fixed[1] / draws, sum_fixed[2] / draws,
                100 * sum_refined[0] / draws, sum_refined[1] / draws, sum_refined[2] / draws);
    // The default (refined) is no worse on the projector's focal length.
    EXPECT_LE(sum_refined[0], sum_fixed[0] * 1.05);
  }
}

// The board moved between the lit image and the patterns, so the projector
// saw it elsewhere: each device alone still fits the pose, the stereo fit
// cannot. How far it must move to exceed max_pose_rms_px, and what it costs
// when it does not, is what docs/calibration.md quotes.
TEST(ScanCalibration, DropsAPoseWhoseBoardMovedAndSaysSo) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  for (const double move_mm : {5.0, 20.0}) {
    for (const double max_pose_rms_px : {1.0, 0.3}) {
      auto observations = ObserveAll(rig, board, 0.05, 0.05, 3);
      testing::BoardPose moved = testing::TenBoardPoses(board)[4];
      moved.translation += cv::Vec3d(0.001 * move_mm, 0.0, 0.0);
      observations[4].projector = testing::ProjectIntoProjector(rig, testing::CornersInCamera(board, moved));
      CalibrationOptions options;
      options.max_pose_rms_px = max_pose_rms_px;
      const auto fit = Calibrate(observations, board, kCameraSize, kProjectorSize, options);
      ASSERT_TRUE(fit.ok()) << fit.status().ToString();
      const PoseReport& pose = fit->poses[4];
      std::printf("board moved %.0f mm, max_pose_rms_px %.1f: pose 4 %s (camera %.3f, projector %.3f px), baseline "
                  "error %.3f mm%s%s\n",
                  move_mm, max_pose_rms_px, pose.used ? "used" : "dropped", pose.camera_rms_px, pose.projector_rms_px,
                  ErrorsOf(*fit, rig).baseline_mm, pose.used ? "" : ": ", pose.dropped_because.c_str());
      const bool expect_drop = move_mm == 20.0 || max_pose_rms_px == 0.3;
      EXPECT_EQ(pose.used, !expect_drop) << move_mm << " mm, " << max_pose_rms_px;
      if (!expect_drop) continue;
      EXPECT_EQ(fit->poses_used, 9);
      EXPECT_NE(pose.dropped_because.find("stereo"), std::string::npos) << pose.dropped_because;
      EXPECT_NE(pose.dropped_because.find("did it move?"), std::string::npos) << pose.dropped_because;
      EXPECT_GT(std::max(pose.camera_rms_px, pose.projector_rms_px), max_pose_rms_px);
      EXPECT_LT(ErrorsOf(*fit, rig).baseline_mm, 0.5);
    }
  }
}

TEST(ScanCalibration, LeavesOutUnfoundCornersAndTooPartialPoses) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  auto observations = ObserveAll(rig, board, 0.05, 0.05, 5);
  observations[0].projector[0] = cv::Point2f(NAN, NAN);  // one corner FindProjectorCorners missed
  for (int i = 0; i < 40; ++i) observations[1].camera[i] = cv::Point2f(NAN, NAN);
  const auto fit = Calibrate(observations, board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_EQ(fit->poses[0].corners, 53);
  EXPECT_TRUE(fit->poses[0].used);
  EXPECT_FALSE(fit->poses[1].used);
  EXPECT_TRUE(std::isnan(fit->poses[1].camera_rms_px));
  EXPECT_NE(fit->poses[1].dropped_because.find("only 14 of 54"), std::string::npos) << fit->poses[1].dropped_because;
  EXPECT_EQ(fit->corners_used, 53 + 8 * 54);
}

TEST(ScanCalibration, RefusesTooFewPosesAndBadShapes) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  auto observations = ObserveAll(rig, board, 0.05, 0.05, 9);
  observations.resize(2);
  auto fit = Calibrate(observations, board, kCameraSize, kProjectorSize);
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(fit.status().message().find("min_poses = 3"), std::string::npos) << fit.status().message();

  observations = ObserveAll(rig, board, 0.05, 0.05, 9);
  observations[3].projector.pop_back();
  fit = Calibrate(observations, board, kCameraSize, kProjectorSize);
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(fit.status().message().find("poses[3].camera and poses[3].projector"), std::string::npos);

  CalibrationOptions options;
  options.max_poses = 5;
  fit = Calibrate(ObserveAll(rig, board, 0.05, 0.05, 9), board, kCameraSize, kProjectorSize, options);
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.status().message(), "poses: at most max_poses = 5, got 10");
}

TEST(ScanCalibration, OptionsCheckNamesTheField) {
  CalibrationOptions options;
  options.min_poses = 2;
  EXPECT_EQ(options.Check().message(), "min_poses must be in [3, 1000], got 2");
  options = {};
  options.max_poses = 2;
  EXPECT_EQ(options.Check().message(), "max_poses must be in [3, 1000], got 2");
  options = {};
  options.max_pose_rms_px = 0;
  EXPECT_EQ(options.Check().message(), "max_pose_rms_px must be in (0, 1000], got 0");
}

// ---- AssessPose --------------------------------------------------------------

TEST(ScanPoseContribution, FirstRepeatedNewTiltAndNewPlace) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  Gaussian noise(11);
  const auto poses = testing::TenBoardPoses(board);
  std::vector<PoseObservation> earlier;

  auto first = AssessPose(earlier, Observe(rig, board, poses[0], 0.05, 0.05, noise), board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_FALSE(first->adds_nothing);
  EXPECT_EQ(first->why, "the first pose");
  EXPECT_TRUE(std::isnan(first->camera_rms_px));
  EXPECT_GT(first->camera_coverage, 0.05);
  EXPECT_DOUBLE_EQ(first->camera_coverage, first->camera_new_area);

  for (int i = 0; i < 4; ++i) earlier.push_back(Observe(rig, board, poses[i], 0.05, 0.05, noise));
  // The same board again, moved 3 mm and turned 2 degrees: nothing new.
  const testing::BoardPose again = testing::PoseAt(board, 25 + 2, 0, 0, {0.003, 0.0, 0.6});
  auto repeated = AssessPose(earlier, Observe(rig, board, again, 0.05, 0.05, noise), board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(repeated.ok()) << repeated.status().ToString();
  std::printf("repeated: %s; rms camera %.3f projector %.3f px, coverage camera %.3f projector %.3f\n",
              repeated->why.c_str(), repeated->camera_rms_px, repeated->projector_rms_px, repeated->camera_coverage,
              repeated->projector_coverage);
  EXPECT_TRUE(repeated->adds_nothing);
  EXPECT_NEAR(repeated->nearest_tilt_deg, 2.0, 0.5);
  EXPECT_LT(repeated->camera_rms_px, 0.15);
  EXPECT_EQ(repeated->corners, 54);

  // Same place, a new tilt.
  const testing::BoardPose tilted = testing::PoseAt(board, -10, 30, 0, {0.0, 0.0, 0.6});
  auto new_tilt = AssessPose(earlier, Observe(rig, board, tilted, 0.05, 0.05, noise), board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(new_tilt.ok());
  std::printf("new tilt: %s\n", new_tilt->why.c_str());
  EXPECT_FALSE(new_tilt->adds_nothing);
  EXPECT_GT(new_tilt->nearest_tilt_deg, 10.0);

  // Pose 0's tilt, in a corner of the image no board covered.
  const testing::BoardPose moved = testing::PoseAt(board, 25, 0, 0, {0.1, 0.1, 0.6});
  auto new_place = AssessPose(earlier, Observe(rig, board, moved, 0.05, 0.05, noise), board, kCameraSize, kProjectorSize);
  ASSERT_TRUE(new_place.ok());
  std::printf("new place: %s\n", new_place->why.c_str());
  EXPECT_FALSE(new_place->adds_nothing);
  EXPECT_LT(new_place->nearest_tilt_deg, 1.0);
  EXPECT_GE(new_place->camera_new_area, 0.05);
}

TEST(ScanPoseContribution, RefusesAPartialCandidateAndBadOptions) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  Gaussian noise(1);
  PoseObservation candidate = Observe(rig, board, testing::TenBoardPoses(board)[0], 0.05, 0.05, noise);
  for (int i = 0; i < 30; ++i) candidate.projector[i] = cv::Point2f(NAN, NAN);
  auto result = AssessPose({}, candidate, board, kCameraSize, kProjectorSize);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("candidate: only 24 of 54"), std::string::npos);
  PoseContributionOptions options;
  options.same_tilt_deg = 91;
  EXPECT_EQ(options.Check().message(), "same_tilt_deg must be in [0, 90], got 91");
}

}  // namespace calibration_test
}  // namespace sltune::scan
