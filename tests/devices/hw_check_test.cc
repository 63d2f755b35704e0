// CheckRig through the Rig interface, on the virtual rig (the Xvfb screen rig
// is checked in hw_x11_test.cc).
#include <gtest/gtest.h>

#include "sltune/devices/hw/rig_check.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw {
namespace {

using core::StatusCode;

TEST(HwCheckRig, MeasuresTheVirtualRig) {
  auto rig = CreateRig("sim:board");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  auto report = CheckRig(**rig);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ((*rig)->state(), RigState::kAvailable);  // released afterwards
  EXPECT_EQ(report->description.camera_width, 640);
  EXPECT_EQ(report->description.camera_height, 480);
  EXPECT_EQ(report->description.projector_columns, 1024);
  EXPECT_EQ(report->latency_frames, -1);  // not a projector-camera rig
  EXPECT_EQ(report->dropped_frames, 0);   // the virtual rig drops nothing
  EXPECT_EQ(report->retried_frames, 0);
  EXPECT_GT(report->captures, 2 + 8);
  EXPECT_GT(report->capture_rate_hz, 0);
  EXPECT_GT(report->contrast, 0.1) << report->ToString();
  EXPECT_LT(report->black_level, report->white_level);
  EXPECT_GT(report->lit_fraction, 0.5) << report->ToString();
  EXPECT_GT(report->noise, 0) << report->ToString();  // the simulator adds camera noise
  EXPECT_LT(report->noise, 0.05) << report->ToString();
  EXPECT_NEAR(report->noise_counts, report->noise * 255, 1e-9);
  ASSERT_TRUE(report->support_measured) << report->ToString();
  EXPECT_GT(report->truth_pixels, 640 * 480 / 2);
  EXPECT_EQ(report->stride, 7);
  EXPECT_GE(report->column_support, 1);
  EXPECT_EQ(report->jacobian_exact, report->column_support < 7);
  const std::string text = report->ToString();
  EXPECT_NE(text.find("640 x 480"), std::string::npos) << text;
  EXPECT_NE(text.find("column support"), std::string::npos) << text;
}

TEST(HwCheckRig, RefusesBadOptionsAndABusyRig) {
  auto rig = CreateRig("sim:board");
  ASSERT_TRUE(rig.ok());
  RigCheckOptions options;
  options.noise_frames = 1;
  EXPECT_EQ(CheckRig(**rig, options).status().code(), StatusCode::kInvalidArgument);
  options = {};
  options.stride = 1;
  EXPECT_EQ(CheckRig(**rig, options).status().code(), StatusCode::kInvalidArgument);
  // Held by a session: the check does not take it.
  ASSERT_TRUE((*rig)->Acquire("session").ok());
  auto busy = CheckRig(**rig);
  ASSERT_FALSE(busy.ok());
  EXPECT_EQ(busy.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ((*rig)->owner(), "session");
  ASSERT_TRUE((*rig)->Release("session").ok());
  // Without the support measurement: quick, and says so.
  options = {};
  options.measure_support = false;
  auto quick = CheckRig(**rig, options);
  ASSERT_TRUE(quick.ok()) << quick.status().ToString();
  EXPECT_FALSE(quick->support_measured);
  EXPECT_EQ(quick->captures, 2 + options.noise_frames);
  EXPECT_NE(quick->ToString().find("not measured"), std::string::npos);
}

}  // namespace
}  // namespace sltune::devices::hw
