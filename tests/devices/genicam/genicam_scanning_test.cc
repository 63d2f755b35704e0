// A calibration and a scan through the real GigE Vision stack
// (virtual_genicam_rig.h), run as the daemon's Calibrate and Scan run them
// (devices::CalibrateThroughRig, devices::ScanThroughRig), against the same
// on the virtual rig directly. Through the stack the rig has no scripted
// poses: the board is moved as a person moves it, between poses (the loop's
// progress callback puts the renderer at the next pose), so the loop runs
// its live-pose path, a real rig's. Both must come out alike: the camera's
// Mono8 is the virtual camera's own 8 bits, and only the camera noise differs
// (the rig's set-up flashes draw from the same noise stream).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <tuple>
#include <vector>

#include "sltune/core/codes.h"
#include "sltune/core/decoder.h"
#include "sltune/devices/calibration_loop.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/scan_pipeline.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "virtual_genicam_rig.h"

namespace sltune::devices::hw {
namespace {

constexpr const char* kOwner = "genicam-scanning-test";
constexpr int kPoses = 10;  // sim:calib's scripted poses

std::unique_ptr<Rig> Preset(const char* spec) {
  auto rig = CreateRig(spec);
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  return rig.ok() ? std::move(*rig) : nullptr;
}

core::StatusOr<CalibrationThroughRig> Calibrate(Rig& rig, const std::vector<int>& poses,
                                                const std::function<void(int)>& move_board) {
  SLTUNE_RETURN_IF_ERROR(rig.Acquire(kOwner));
  CalibrationLoopOptions options;
  options.poses = poses;
  CalibrationLoopCallbacks callbacks;
  callbacks.progress = [&](int pose, int count, std::string_view, double) {
    if (move_board && pose < count) move_board(pose);
  };
  auto calibrated = CalibrateThroughRig(rig, kOwner, {}, options, callbacks);
  (void)rig.Release(kOwner);
  return calibrated;
}

double RelativeError(double got, double want) { return std::abs(got - want) / std::abs(want); }

TEST(GenicamScanning, CalibratesThroughGigEVisionAsOnTheVirtualRigDirectly) {
  std::vector<int> scripted(kPoses);
  for (int i = 0; i < kPoses; ++i) scripted[static_cast<std::size_t>(i)] = i;
  auto direct_rig = Preset("sim:calib");
  ASSERT_NE(direct_rig, nullptr);
  auto scene = sim::SceneOf(*direct_rig);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  const scan::Calibration truth = sim::TrueCalibration(*scene);
  auto direct = Calibrate(*direct_rig, scripted, nullptr);
  ASSERT_TRUE(direct.ok()) << direct.status().ToString();
  ASSERT_TRUE(direct->calibration.has_value());

  auto made = testing::MakeVirtualGenicamRig(Preset("sim:calib"));
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  ASSERT_EQ((*made)->rig->Describe().scripted_poses, 0) << "a camera rig has only live poses";
  auto through = Calibrate(*(*made)->rig, std::vector<int>(kPoses, -1), (*made)->set_pose);
  ASSERT_TRUE(through.ok()) << through.status().ToString();
  ASSERT_TRUE(through->calibration.has_value());

  const scan::Calibration& d = *direct->calibration;
  const scan::Calibration& t = *through->calibration;
  std::printf("[genicam calibration] direct: %d poses, stereo RMS %.3f px, camera fx %.2f, projector fx %.2f, "
              "baseline %.2f mm; through GigE Vision: %d poses, %.3f px, %.2f, %.2f, %.2f mm; truth %.2f, %.2f, "
              "%.2f mm\n",
              d.poses_used, d.stereo_rms_px, d.camera.fx(), d.projector.fx(), 1e3 * d.baseline_m(), t.poses_used,
              t.stereo_rms_px, t.camera.fx(), t.projector.fx(), 1e3 * t.baseline_m(), truth.camera.fx(),
              truth.projector.fx(), 1e3 * truth.baseline_m());
  // A live pose that adds too little is refused (a scripted one is always
  // kept: calibration_loop.h); the board was found in every one.
  for (const PoseOutcome& outcome : through->poses.outcomes) {
    EXPECT_TRUE(outcome.captured.found) << "pose " << outcome.index << ": " << outcome.reason;
    if (!outcome.accepted) {
      std::printf("[genicam calibration] pose %d refused: %s\n", outcome.index, outcome.reason.c_str());
      EXPECT_TRUE(outcome.assessment.has_value() && outcome.assessment->adds_nothing) << outcome.reason;
    }
  }
  EXPECT_GE(t.poses_used, d.poses_used - 2);
  EXPECT_LT(t.stereo_rms_px, 2 * d.stereo_rms_px + 0.05);
  // Each as close to the truth as the direct calibration, within its own error and 0.2 %.
  for (const auto& [name, got, want, direct_value] :
       std::vector<std::tuple<const char*, double, double, double>>{
           {"camera fx", t.camera.fx(), truth.camera.fx(), d.camera.fx()},
           {"camera fy", t.camera.fy(), truth.camera.fy(), d.camera.fy()},
           {"projector fx", t.projector.fx(), truth.projector.fx(), d.projector.fx()},
           {"projector fy", t.projector.fy(), truth.projector.fy(), d.projector.fy()},
           {"baseline", t.baseline_m(), truth.baseline_m(), d.baseline_m()}}) {
    EXPECT_LT(RelativeError(got, want), RelativeError(direct_value, want) + 0.002)
        << name << ": through " << got << ", direct " << direct_value << ", truth " << want;
  }
}

TEST(GenicamScanning, ScansThroughGigEVisionAsOnTheVirtualRigDirectly) {
  auto direct_rig = Preset("sim:objects");
  ASSERT_NE(direct_rig, nullptr);
  auto scene = sim::SceneOf(*direct_rig);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  const scan::Calibration geometry = sim::TrueCalibration(*scene);
  core::GrayCodeSpec gray;
  gray.num_columns = direct_rig->Describe().projector_columns;
  auto patterns = core::MakeGrayCode(gray);
  ASSERT_TRUE(patterns.ok()) << patterns.status().ToString();
  auto spec = core::DecoderSpec::Parse("zncc");
  ASSERT_TRUE(spec.ok());
  auto decoder = core::Decoder::Create(*spec, patterns->num_patterns());
  ASSERT_TRUE(decoder.ok()) << decoder.status().ToString();
  ScanOptions options;
  options.camera_bits = 8;
  auto scan_on = [&](Rig& rig) -> core::StatusOr<RigScan> {
    SLTUNE_RETURN_IF_ERROR(rig.Acquire(kOwner));
    RigImagingSystem system(rig, kOwner);
    auto scanned = ScanThroughRig(system, *patterns, *decoder, geometry, options);
    (void)rig.Release(kOwner);
    return scanned;
  };
  auto direct = scan_on(*direct_rig);
  ASSERT_TRUE(direct.ok()) << direct.status().ToString();
  auto made = testing::MakeVirtualGenicamRig(Preset("sim:objects"));
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  auto through = scan_on(*(*made)->rig);
  ASSERT_TRUE(through.ok()) << through.status().ToString();

  ASSERT_EQ(through->depth.depth_m.size(), direct->depth.depth_m.size());
  std::vector<double> differences;
  int only_direct = 0, only_through = 0;
  for (std::size_t i = 0; i < direct->depth.depth_m.size(); ++i) {
    const bool a = std::isfinite(direct->depth.depth_m[i]), b = std::isfinite(through->depth.depth_m[i]);
    only_direct += a && !b;
    only_through += b && !a;
    if (a && b) differences.push_back(std::abs(direct->depth.depth_m[i] - through->depth.depth_m[i]));
  }
  ASSERT_FALSE(differences.empty());
  std::nth_element(differences.begin(), differences.begin() + differences.size() / 2, differences.end());
  const double median_mm = 1e3 * differences[differences.size() / 2];
  std::printf("[genicam scan] %zu points in both, %d only direct, %d only through GigE Vision; median depth "
              "difference %.3f mm; unlit %lld / %lld\n",
              differences.size(), only_direct, only_through, median_mm,
              direct->lit.unlit, through->lit.unlit);
  const double both = static_cast<double>(differences.size());
  EXPECT_LT(only_direct + only_through, 0.02 * both) << "the same pixels decided, up to noise";
  EXPECT_LT(median_mm, 0.5) << "the same depth, up to noise";
}

}  // namespace
}  // namespace sltune::devices::hw
