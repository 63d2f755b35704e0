// The rig operations' message conversions (server/src/spec_convert_rig.cc):
// images, patterns, decode options, corner lists and scan geometry.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "spec_convert.h"

namespace sltune::server {
namespace {

TEST(SpecConvertRig, ImagesAndPatternsKeepTheirShapeAndValues) {
  const v1::FloatImage image = ToImage(3, 2, {0, 1, 2, 3, 4, 5});
  EXPECT_EQ(image.width(), 3);
  EXPECT_EQ(image.height(), 2);
  ASSERT_EQ(image.values_size(), 6);
  EXPECT_EQ(image.values(5), 5.0f);

  core::PatternSet patterns(2, 8);
  patterns.values()[9] = 0.25f;
  const v1::PatternSet proto = PatternsToProto(patterns);
  EXPECT_EQ(proto.num_patterns(), 2);
  EXPECT_EQ(proto.num_columns(), 8);
  ASSERT_EQ(proto.values_size(), 16);
  EXPECT_EQ(proto.values(9), 0.25f);
  EXPECT_TRUE(proto.session_id().empty());
}

TEST(SpecConvertRig, DecodeOptionsKeepCoreDefaultsAndNameTheirField) {
  v1::DecodeOptions in;
  auto defaults = ResolveOptions(/*present=*/false, in, 64);
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->min_column, core::DecodeOptions{}.min_column);
  in.set_min_column(10);
  in.set_max_column(20);
  auto set = ResolveOptions(true, in, 64);
  ASSERT_TRUE(set.ok()) << set.status().message();
  EXPECT_EQ(set->min_column, 10);
  EXPECT_EQ(set->max_column, 20);
  in.set_max_column(64);
  auto beyond = ResolveOptions(true, in, 64);
  ASSERT_FALSE(beyond.ok());
  EXPECT_EQ(beyond.status().message(),
            "options.max_column must be -1 (the projector's end) or in [0, 63], got 64");
}

TEST(SpecConvertRig, CornerListsAreCheckedAndWrittenBack) {
  google::protobuf::RepeatedField<float> xy;
  for (float v : {1.0f, 2.0f, 3.0f, 4.0f}) xy.Add(v);
  auto points = PointsOf(xy, 2, "prior_poses[0].camera");
  ASSERT_TRUE(points.ok());
  EXPECT_EQ((*points)[1].x, 3.0f);
  auto short_list = PointsOf(xy, 3, "prior_poses[0].camera");
  ASSERT_FALSE(short_list.ok());
  EXPECT_EQ(short_list.status().message(),
            "prior_poses[0].camera must hold 2 x 3 values (x y per corner), got 4");
  xy.Set(3, std::numeric_limits<float>::quiet_NaN());
  EXPECT_FALSE(PointsOf(xy, 2, "f").ok());

  scan::PoseObservation pose;
  pose.camera = {{1, 2}, {3, 4}};
  pose.projector = {{5, 6}, {7, 8}};
  const v1::PoseCorners corners = CornersToProto(pose);
  ASSERT_EQ(corners.camera_size(), 4);
  ASSERT_EQ(corners.projector_size(), 4);
  EXPECT_EQ(corners.camera(2), 3.0f);
  EXPECT_EQ(corners.projector(3), 8.0f);
}

TEST(SpecConvertRig, ScanGeometryCarriesDepthPointsCountsAndTheCamera) {
  scan::DepthMap depth;
  depth.width = 2;
  depth.height = 1;
  depth.depth_m = {0.5f, std::numeric_limits<float>::quiet_NaN()};
  depth.points = {cv::Point3f(0.1f, 0.2f, 0.5f)};
  depth.pixel_index = {0};
  depth.counts.points = 1;
  depth.counts.undecided = 1;
  scan::Calibration calibration;
  calibration.camera.matrix = cv::Matx33d(100, 0, 1, 0, 110, 0.5, 0, 0, 1);
  const v1::ScanGeometry geometry = ToProto(depth, calibration, 2, 1);
  EXPECT_EQ(geometry.depth().width(), 2);
  ASSERT_EQ(geometry.depth().values_size(), 2);
  EXPECT_EQ(geometry.depth().values(0), 0.5f);
  ASSERT_EQ(geometry.points_size(), 3);
  EXPECT_EQ(geometry.points(2), 0.5f);
  ASSERT_EQ(geometry.point_pixels_size(), 1);
  EXPECT_EQ(geometry.counts().pixels(), 2);
  EXPECT_EQ(geometry.counts().points(), 1);
  EXPECT_EQ(geometry.counts().undecided(), 1);
  EXPECT_EQ(geometry.camera().fx(), 100);
  EXPECT_EQ(geometry.camera().fy(), 110);
  EXPECT_EQ(geometry.camera().cy(), 0.5);
}

TEST(SpecConvertRig, CalibrationAndTriangulationRequestsAreChecked) {
  auto bad = CalibrationOfRequest("{not json");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.status().message().rfind("calibration_json: ", 0), 0u);
  v1::TriangulationOptions options;
  auto defaults = TriangulationOfRequest(options);
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->max_depth_m, scan::TriangulationOptions{}.max_depth_m);
  options.set_min_depth_m(-1);
  auto refused = TriangulationOfRequest(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message().rfind("triangulation.", 0), 0u);
}

}  // namespace
}  // namespace sltune::server
