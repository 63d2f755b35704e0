// Issue 27, item 7, through the daemon (a real manager behind the gRPC
// service, whose calibration pool flushes denormals like sltuned's): prior
// poses that are no views of the rig, a subnormal square size, a warm-start
// decoder that Decode and Scan refuse, and the messages of a bad board and of
// scripted poses on a rig without any. Real prior poses still calibrate.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "sltune/core/float_environment.h"
#include "sltune/core/format_number.h"
#include "sltune/devices/calibration_capture.h"
#include "sltune/devices/rig.h"
#include "sltune/server/session_manager.h"
#include "small_sessions.h"
#include "spec_convert.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

// The first poses of sim:calib as the interactive client keeps them
// (CalibrationPose.corners_xy), captured once for the whole program.
const std::vector<v1::PoseCorners>& RealPoses() {
  static const std::vector<v1::PoseCorners> poses = [] {
    std::vector<v1::PoseCorners> out;
    auto rig = devices::CreateRig("sim:calib");
    if (!rig.ok() || !(*rig)->Acquire("test").ok()) return out;
    for (int pose = 0; pose < 4; ++pose) {
      auto captured = devices::CaptureCalibrationPose(**rig, "test", pose,
                                                      devices::CalibrationCaptureOptions{});
      if (!captured.ok() || !captured->found) return std::vector<v1::PoseCorners>{};
      v1::PoseCorners corners;
      for (const cv::Point2f& p : captured->observation.camera) {
        corners.add_camera(p.x);
        corners.add_camera(p.y);
      }
      for (const cv::Point2f& p : captured->observation.projector) {
        corners.add_projector(p.x);
        corners.add_projector(p.y);
      }
      out.push_back(std::move(corners));
    }
    return out;
  }();
  return poses;
}

// Made-up corners that are a perfect view of a 9 x 6 board in each device (a
// grid), so only their repetition gives them away.
v1::PoseCorners GridPose() {
  v1::PoseCorners pose;
  for (int row = 0; row < 6; ++row) {
    for (int column = 0; column < 9; ++column) {
      pose.add_camera(100.0f + 30.0f * column);
      pose.add_camera(100.0f + 30.0f * row);
      pose.add_projector(200.0f + 40.0f * column);
      pose.add_projector(150.0f + 40.0f * row);
    }
  }
  return pose;
}

class CalibrateChecksTest : public InProcessDaemonTest {
 protected:
  void SetUp() override { StartDaemon(); }

  // The call's final status; the result, if one came, in *result.
  grpc::Status Calibrate(const v1::CalibrateRequest& request,
                         v1::CalibrationResult* result = nullptr) {
    grpc::ClientContext context;
    auto reader = stub_->Calibrate(&context, request);
    v1::CalibrationEvent event;
    while (reader->Read(&event))
      if (event.has_result() && result != nullptr) *result = event.result();
    return reader->Finish();
  }

  static v1::CalibrateRequest OnCalib() {
    v1::CalibrateRequest request;
    request.set_rig("sim:calib");
    request.add_scripted_poses(4);  // one capture: the old code ran this far
    return request;
  }

};

TEST_F(CalibrateChecksTest, ThreeIdenticalJunkPriorPosesAreRefused) {
  // On d9fb782 such poses calibrated: stereo RMS 0.008 px, a 124.8 m baseline.
  v1::CalibrateRequest request = OnCalib();
  for (int i = 0; i < 3; ++i) *request.add_prior_poses() = GridPose();
  const grpc::Status status = Calibrate(request);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find(
                "prior_poses[1] repeats prior_poses[0]: its camera corners are 0 px RMS from "
                "that pose's, less than 1 px"),
            std::string::npos)
      << status.error_message();
}

TEST_F(CalibrateChecksTest, PriorPosesThatAreNoViewOrOfAnotherRigAreRefused) {
  ASSERT_EQ(RealPoses().size(), 4u);
  v1::CalibrateRequest request = OnCalib();
  for (const v1::PoseCorners& pose : RealPoses()) *request.add_prior_poses() = pose;
  // Pose 2 with two camera corners swapped: a view of no board. (All of
  // them reversed would be the board turned by half a turn, a view.)
  auto* camera = request.mutable_prior_poses(2)->mutable_camera();
  std::swap(*camera->Mutable(0), *camera->Mutable(2 * 30));
  std::swap(*camera->Mutable(1), *camera->Mutable(2 * 30 + 1));
  grpc::Status status = Calibrate(request);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(
      status.error_message().find("prior_poses[2].camera: the corners are no view of the board"),
      std::string::npos)
      << status.error_message();

  // Pose 1's projector corners 20 px lower, across the epipolar lines (along
  // them would be another depth), as if the projector had tilted by 1.3
  // degrees for that pose alone: each list is still a view of the board.
  request = OnCalib();
  for (const v1::PoseCorners& pose : RealPoses()) *request.add_prior_poses() = pose;
  for (int i = 0; i < 54; ++i)
    *request.mutable_prior_poses(1)->mutable_projector()->Mutable(2 * i + 1) += 20.0f;
  status = Calibrate(request);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find(
                "prior_poses[1]: its camera and projector corners are not in the rig's "
                "relative pose of the other poses"),
            std::string::npos)
      << status.error_message();
}

TEST_F(CalibrateChecksTest, RealPriorPosesStillCalibrate) {
  ASSERT_EQ(RealPoses().size(), 4u);
  v1::CalibrateRequest request = OnCalib();
  for (const v1::PoseCorners& pose : RealPoses()) *request.add_prior_poses() = pose;
  v1::CalibrationResult result;
  const grpc::Status status = Calibrate(request, &result);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(result.poses_used(), 5);
  EXPECT_NEAR(result.baseline_m(), 0.12, 2e-3);
  EXPECT_LT(result.stereo_rms_px(), 0.3);
}

TEST_F(CalibrateChecksTest, ASubnormalOrNonPositiveSquareIsRefusedNotReadAsUnset) {
  // The calibration pool's threads treat denormals as zero: compared with 0
  // there, 5e-324 was "unset" and the calibration ran with 3 cm squares.
  ASSERT_TRUE(core::CanFlushDenormals());
  for (const double square :
       {5e-324, std::numeric_limits<double>::denorm_min() * 1e6, -0.0, -0.03}) {
    v1::CalibrateRequest request = OnCalib();
    request.mutable_board()->set_square_m(square);
    const grpc::Status status = Calibrate(request);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << square;
    // The refused value as sent: a worker would print 5e-324 as 0.
    EXPECT_EQ(status.error_message(),
              "board.square_m must be in [1e-04, 1], got " + core::FormatNumber(square));
  }
}

TEST_F(CalibrateChecksTest, MessagesNameTheBoardOnceAndARigWithoutScriptedPoses) {
  v1::CalibrateRequest request = OnCalib();
  request.mutable_board()->set_inner_columns(2);
  grpc::Status status = Calibrate(request);
  EXPECT_EQ(status.error_message(), "board.inner_columns must be in [3, 64], got 2");

  v1::CalibrateRequest scripted;
  scripted.set_rig("sim:board");  // a scene without scripted poses
  scripted.add_scripted_poses(0);
  status = Calibrate(scripted);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(status.error_message().find("[0, -1]"), std::string::npos) << status.error_message();
  EXPECT_NE(
      status.error_message().find("scripted_poses must be empty: the rig has no scripted poses"),
      std::string::npos)
      << status.error_message();
}

TEST_F(CalibrateChecksTest, AWarmStartDecoderGetsDecodesAndScansCheck) {
  v1::DecoderSource tuned;
  tuned.set_spec("zncc");
  tuned.set_tune_iterations(-1);
  v1::CreateSessionRequest create;
  create.set_rig("sim:board");
  create.mutable_spec()->set_decoder(
      "zncc");  // as the warm start's, so only tune_iterations is wrong
  create.mutable_warm_start()->mutable_patterns()->set_code("mps16");
  *create.mutable_warm_start()->mutable_decoder() = tuned;
  grpc::ClientContext context;
  v1::Session session;
  const grpc::Status status = stub_->CreateSession(&context, create, &session);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "created " << session.id();
  EXPECT_NE(
      status.error_message().find("warm_start.decoder.tune_iterations must be 0 for a warm start"),
      std::string::npos)
      << status.error_message();
  // The manager's one check, for each use: the same refusal.
  tuned.set_tune_iterations(5);
  EXPECT_EQ(CheckDecoderRequest("decoder", tuned, DecoderUse::kDecode).code(),
            core::StatusCode::kInvalidArgument);
  EXPECT_EQ(CheckDecoderRequest("decoder", tuned, DecoderUse::kScan).code(),
            core::StatusCode::kInvalidArgument);
  EXPECT_EQ(CheckDecoderRequest("decoder", tuned, DecoderUse::kWarmStart).code(),
            core::StatusCode::kInvalidArgument);
  EXPECT_TRUE(CheckDecoderRequest("decoder", tuned, DecoderUse::kEvaluate).ok());
  tuned.set_tune_iterations(-1);
  EXPECT_EQ(CheckDecoderRequest("decoder", tuned, DecoderUse::kEvaluate).message(),
            "decoder.tune_iterations must be in [0, 100000], got -1");
}

}  // namespace
}  // namespace sltune::server
