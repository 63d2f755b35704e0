// The edges: calibrations that cannot be used, sizes at and past the limits.
#include <gtest/gtest.h>

#include <cmath>

#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace extremes_test {

std::string CheckMessage(const Calibration& c) { return c.Check().message(); }

TEST(ScanExtremes, TheVirtualRigCalibrationPasses) {
  const Calibration rig = testing::VirtualRigCalibration();
  EXPECT_TRUE(rig.Check().ok()) << rig.Check().ToString();
  EXPECT_NEAR(rig.baseline_m(), 0.12, 1e-15);
}

TEST(ScanExtremes, SingularAndMalformedMatricesAreRefused) {
  Calibration c = testing::VirtualRigCalibration();
  c.camera.matrix = cv::Matx33d::zeros();
  EXPECT_EQ(CheckMessage(c), "camera.fx must be in (0, 1e+06], got 0");
  c = testing::VirtualRigCalibration();
  c.projector.matrix(2, 2) = 0;  // singular: its last row is zero
  EXPECT_EQ(CheckMessage(c), "projector.matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)");
  c = testing::VirtualRigCalibration();
  c.camera.matrix(0, 1) = 0.5;  // skew
  EXPECT_EQ(CheckMessage(c), "camera.matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)");
  c = testing::VirtualRigCalibration();
  c.camera.matrix(1, 1) = NAN;
  EXPECT_EQ(CheckMessage(c), "camera.fy must be in (0, 1e+06], got nan");
  c = testing::VirtualRigCalibration();
  c.projector.matrix(0, 0) = 2e6;
  EXPECT_EQ(CheckMessage(c), "projector.fx must be in (0, 1e+06], got 2e+06");
  c = testing::VirtualRigCalibration();
  c.R = cv::Matx33d::zeros();
  EXPECT_EQ(CheckMessage(c).substr(0, 22), "R must be a rotation (");
  c = testing::VirtualRigCalibration();
  c.R = cv::Matx33d(1, 0, 0, 0, 1, 0, 0, 0, -1);  // a reflection: orthogonal, det -1
  EXPECT_EQ(CheckMessage(c).substr(0, 22), "R must be a rotation (");
  c = testing::VirtualRigCalibration();
  c.T = cv::Vec3d(0, 0, 0);
  EXPECT_EQ(CheckMessage(c), "T must not be zero (the baseline |T| is 0)");
  c = testing::VirtualRigCalibration();
  c.T[1] = INFINITY;
  EXPECT_EQ(CheckMessage(c), "T.y must be in [-1000, 1000], got inf");
  c = testing::VirtualRigCalibration();
  c.camera.distortion[2] = -2e4;
  EXPECT_EQ(CheckMessage(c), "camera.distortion.p1 must be in [-10000, 10000], got -20000");
}

TEST(ScanExtremes, SizesAtAndPastTheLimits) {
  Calibration c = testing::VirtualRigCalibration();
  c.camera.width = 0;
  EXPECT_EQ(CheckMessage(c), "camera.width must be in [16, 16384], got 0");
  c.camera.width = 16385;
  EXPECT_EQ(CheckMessage(c), "camera.width must be in [16, 16384], got 16385");
  c.camera.width = 16;
  c.camera.height = 16;
  EXPECT_TRUE(c.Check().ok());
  // A 16 x 16 camera triangulates (nothing decoded, but it runs).
  const auto map = Triangulate(c, std::vector<float>(256, NAN), 16, 16);
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->counts.undecided, 256);

  const BoardSpec board;
  const auto fit = Calibrate({}, board, cv::Size(0, 0), cv::Size(1024, 768));
  EXPECT_EQ(fit.status().message(), "camera.width must be in [16, 16384], got 0");
  const auto fit2 = Calibrate({}, board, cv::Size(640, 480), cv::Size(1024, 8));
  EXPECT_EQ(fit2.status().message(), "projector.height must be in [16, 16384], got 8");
  const auto assess = AssessPose({}, PoseObservation{}, board, cv::Size(640, 480), cv::Size(0, 768));
  EXPECT_EQ(assess.status().message(), "projector.width must be in [16, 16384], got 0");
  const auto none = Calibrate({}, board, cv::Size(640, 480), cv::Size(1024, 768));
  EXPECT_EQ(none.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_EQ(none.status().message(), "only 0 of 0 poses are usable, min_poses = 3 (dropped: none dropped)");
}

TEST(ScanExtremes, PoseCountsAreChecked) {
  Calibration c = testing::VirtualRigCalibration();
  c.poses = {PoseReport{54, 0.1, 0.1, true, ""}};
  EXPECT_EQ(CheckMessage(c), "poses_used must count the used poses (1), got 0");
  c.poses_used = 1;
  EXPECT_EQ(CheckMessage(c), "corners_used must count the used poses' corners (54), got 0");
  c.corners_used = 54;
  EXPECT_TRUE(c.Check().ok());
  c.poses[0].corners = 55;
  EXPECT_EQ(CheckMessage(c), "poses[0].corners must be in [0, 54], got 55");
  c.poses[0].corners = 54;
  c.poses[0].camera_rms_px = NAN;
  EXPECT_EQ(CheckMessage(c), "poses[0].camera_rms_px must be in [0, 1e+06], got nan");
}

}  // namespace extremes_test
}  // namespace sltune::scan
