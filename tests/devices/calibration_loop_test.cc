// The calibration loop through the virtual rig (devices/calibration_loop.h):
// a repeated pose is refused by scan::AssessPose and the fit uses the others,
// every distinct scripted pose is kept even when it adds nothing,
// the per-pose callback comes once per pose in order, the stop predicate ends
// the loop, and too few kept poses give no fit.
#include "sltune/devices/calibration_loop.h"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "sltune/devices/rig.h"

namespace sltune::devices {
namespace {

constexpr const char* kLoopOwner = "calibration-loop-test";

std::unique_ptr<Rig> AcquiredCalib() {
  auto rig = CreateRig("sim:calib");
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return nullptr;
  EXPECT_TRUE((*rig)->Acquire(kLoopOwner).ok());
  return std::move(*rig);
}

TEST(CalibrationLoopTest, ARepeatedPoseIsRefusedAndTheOthersCalibrate) {
  std::unique_ptr<Rig> rig = AcquiredCalib();
  ASSERT_NE(rig, nullptr);
  CalibrationLoopOptions options;
  options.poses = {0, 0, 1, 2};
  std::vector<PoseOutcome> seen;
  std::vector<std::string> phases;
  CalibrationLoopCallbacks callbacks;
  callbacks.pose = [&](const PoseOutcome& outcome) { seen.push_back(outcome); };
  callbacks.progress = [&](int pose, int poses, std::string_view phase, double) {
    EXPECT_EQ(poses, 4);
    phases.push_back(std::to_string(pose) + " " + std::string(phase));
  };
  auto calibrated = CalibrateThroughRig(*rig, kLoopOwner, {}, options, callbacks);
  ASSERT_TRUE(calibrated.ok()) << calibrated.status().ToString();

  ASSERT_EQ(seen.size(), 4u) << "the callback comes once per pose";
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(seen[static_cast<std::size_t>(i)].index, i);
    EXPECT_EQ(seen[static_cast<std::size_t>(i)].captured.scripted_pose,
              options.poses[static_cast<std::size_t>(i)]);
    EXPECT_TRUE(seen[static_cast<std::size_t>(i)].captured.found) << i;
    EXPECT_FALSE(seen[static_cast<std::size_t>(i)].reason.empty()) << i;
  }
  EXPECT_TRUE(seen[0].accepted && seen[2].accepted && seen[3].accepted);
  EXPECT_FALSE(seen[1].accepted) << "the same view twice adds nothing: " << seen[1].reason;
  ASSERT_TRUE(seen[1].assessment.has_value());
  EXPECT_TRUE(seen[1].assessment->adds_nothing);

  ASSERT_EQ(calibrated->poses.outcomes.size(), 4u);
  EXPECT_EQ(calibrated->poses.kept.size(), 3u);
  const RigDescription d = rig->Describe();
  EXPECT_EQ(calibrated->poses.camera_size, cv::Size(d.camera_width, d.camera_height));
  ASSERT_TRUE(calibrated->calibration.has_value());
  EXPECT_EQ(calibrated->calibration->poses_used, 3);
  EXPECT_NEAR(calibrated->calibration->baseline_m(), 0.12, 0.005);
  ASSERT_FALSE(phases.empty());
  EXPECT_EQ(phases.front().rfind("0 ", 0), 0u) << phases.front();
  EXPECT_EQ(phases.back(), "4 calibrating");
}

// A scripted run keeps every scripted pose whose board it found, also one
// that AssessPose finds adds nothing (sim:calib has one: before this rule the
// loop kept 9 of its 10 poses, docs/scanning.md).
TEST(CalibrationLoopTest, EveryScriptedPoseIsKeptEvenOneThatAddsNothing) {
  std::unique_ptr<Rig> rig = AcquiredCalib();
  ASSERT_NE(rig, nullptr);
  CalibrationLoopOptions options;
  for (int pose = 0; pose < rig->Describe().scripted_poses; ++pose) options.poses.push_back(pose);
  ASSERT_GE(options.poses.size(), 4u);
  auto captured = CaptureCalibrationPoses(*rig, kLoopOwner, {}, options);
  ASSERT_TRUE(captured.ok()) << captured.status().ToString();
  int adding_nothing = 0;
  for (const PoseOutcome& outcome : captured->outcomes) {
    ASSERT_TRUE(outcome.captured.found) << outcome.index << ": " << outcome.reason;
    EXPECT_TRUE(outcome.accepted) << outcome.index << ": " << outcome.reason;
    if (outcome.assessment && outcome.assessment->adds_nothing) {
      ++adding_nothing;
      EXPECT_NE(outcome.reason.find("kept as a scripted pose"), std::string::npos) << outcome.reason;
    }
  }
  EXPECT_GE(adding_nothing, 1) << "sim:calib scripts a pose that adds nothing: the rule must have been met";
  EXPECT_EQ(captured->kept.size(), options.poses.size());
}

TEST(CalibrationLoopTest, TheStopPredicateEndsTheLoop) {
  std::unique_ptr<Rig> rig = AcquiredCalib();
  ASSERT_NE(rig, nullptr);
  CalibrationLoopOptions options;
  options.poses = {0, 1, 2};
  int poses_seen = 0;
  CalibrationLoopCallbacks callbacks;
  callbacks.pose = [&](const PoseOutcome&) { ++poses_seen; };
  callbacks.stop = [&] { return poses_seen >= 1; };
  callbacks.stopped_message = "stopped by the test";
  auto calibrated = CalibrateThroughRig(*rig, kLoopOwner, {}, options, callbacks);
  ASSERT_FALSE(calibrated.ok());
  EXPECT_EQ(calibrated.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_EQ(calibrated.status().message(), "stopped by the test");
  EXPECT_EQ(poses_seen, 1);
}

TEST(CalibrationLoopTest, TooFewKeptPosesGiveNoFitAndAStopComesBeforeIt) {
  CalibrationLoopOptions options;
  CalibrationPoses poses;
  poses.kept.resize(static_cast<std::size_t>(options.calibration.min_poses - 1));
  poses.camera_size = {640, 480};
  poses.projector_size = {1024, 768};
  auto none = FitCalibration(poses, options);
  ASSERT_TRUE(none.ok()) << none.status().ToString();
  EXPECT_FALSE(none->has_value());

  poses.kept.resize(static_cast<std::size_t>(options.calibration.min_poses));
  CalibrationLoopCallbacks callbacks;
  callbacks.stop = [] { return true; };
  auto stopped = FitCalibration(poses, options, callbacks);
  ASSERT_FALSE(stopped.ok());
  EXPECT_EQ(stopped.status().message(), callbacks.stopped_message);
}

TEST(CalibrationLoopTest, ACaptureErrorCarriesTheCallersPrefix) {
  auto rig = CreateRig("sim:calib");  // not acquired: the capture fails
  ASSERT_TRUE(rig.ok());
  CalibrationLoopOptions options;
  options.poses = {0};
  options.capture_error_prefix = "rig \"sim:calib\": ";
  int poses_seen = 0;
  CalibrationLoopCallbacks callbacks;
  callbacks.pose = [&](const PoseOutcome&) { ++poses_seen; };
  auto captured = CaptureCalibrationPoses(**rig, kLoopOwner, {}, options, callbacks);
  ASSERT_FALSE(captured.ok());
  EXPECT_EQ(captured.status().message().rfind(options.capture_error_prefix, 0), 0u)
      << captured.status().message();
  EXPECT_EQ(poses_seen, 0);
}

}  // namespace
}  // namespace sltune::devices
