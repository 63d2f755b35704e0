// The calibration presets (issue 16): at every scripted pose the board is
// inside the camera image and lit by the projector, and OpenCV's
// findChessboardCornersSB finds all 9 x 6 inner corners of a white capture
// within 0.15 pixels of their true projections, computed here from the
// scene's geometry (not from the renderer).
//
// How the corners are found matters as much as the image: on the 640 x 480
// frame itself (squares of 12-25 pixels, tilted up to 42 degrees) SB's corners
// are off by up to 0.45 pixels (mean 0.07-0.12) whatever the flags; on a 2x
// bilinear enlargement with CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY by at most
// 0.14 (mean 0.03-0.06). Calibration code should detect the same way.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices::sim {
namespace calib_presets_test {
namespace {

constexpr int kMarginPixels = 8;  // the board keeps this far from the image's edges
constexpr float kUpsample = 2.0f;  // corners are found on the frame enlarged this much (see above)

// world = Rz * Ry * Rx * local + center (docs/virtual-rig.md, "Frames").
cv::Point3d PlaceOnBoard(const ObjectPose& pose, double x, double y) {
  const double deg = M_PI / 180.0;
  const double rx = pose.rotation_deg[0] * deg, ry = pose.rotation_deg[1] * deg, rz = pose.rotation_deg[2] * deg;
  const cv::Matx33d Rx(1, 0, 0, 0, std::cos(rx), -std::sin(rx), 0, std::sin(rx), std::cos(rx));
  const cv::Matx33d Ry(std::cos(ry), 0, std::sin(ry), 0, 1, 0, -std::sin(ry), 0, std::cos(ry));
  const cv::Matx33d Rz(std::cos(rz), -std::sin(rz), 0, std::sin(rz), std::cos(rz), 0, 0, 0, 1);
  const cv::Vec3d world = Rz * Ry * Rx * cv::Vec3d(x, y, 0.0) + cv::Vec3d(pose.center[0], pose.center[1], pose.center[2]);
  return {world[0], world[1], world[2]};
}

class CalibPreset : public ::testing::TestWithParam<std::string> {};

TEST_P(CalibPreset, EveryPoseShowsAllCornersWhereTheGeometrySaysTheyAre) {
  auto rig = CreateRig("sim:" + GetParam());
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  auto scene = SceneOf(**rig);
  ASSERT_TRUE(scene.ok());
  ASSERT_EQ(scene->objects.size(), 1u);
  const Object& board = scene->objects[0];
  const Texture& chess = board.material.albedo;
  ASSERT_EQ(chess.kind, Texture::Kind::kChessboard);
  ASSERT_EQ(chess.squares, (std::array<int, 2>{10, 7}));
  const RigDescription d = (*rig)->Describe();
  ASSERT_EQ(d.scripted_poses, 10);
  ASSERT_EQ(board.poses.size(), 10u);
  const CameraModel& cam = scene->camera;
  const double cx = cam.cx.value_or(0.5 * (cam.width - 1)), cy = cam.cy.value_or(0.5 * (cam.height - 1));
  ASSERT_TRUE((*rig)->Acquire("t").ok());
  const core::PatternSet white(1, d.projector_columns, 1.0f);
  const cv::Size inner(chess.squares[0] - 1, chess.squares[1] - 1);

  double worst = 0;
  // Per image corner, how close the nearest board pixel of any pose comes (max(|dx|, |dy|), pixels).
  const int corner_x[4] = {0, cam.width - 1, 0, cam.width - 1}, corner_y[4] = {0, 0, cam.height - 1, cam.height - 1};
  int reach[4] = {cam.width, cam.width, cam.width, cam.width};
  for (int pose = 0; pose < d.scripted_poses; ++pose) {
    SCOPED_TRACE("pose " + std::to_string(pose));
    const ObjectPose& placed = board.poses[static_cast<std::size_t>(pose)];
    EXPECT_GE(placed.center[2], 0.6);  // m
    EXPECT_LE(placed.center[2], 1.0);

    // Inside the image with a margin, and lit wherever it is seen (nothing else is in the scene).
    auto truth = TruthOf(**rig, pose);
    ASSERT_TRUE(truth.ok()) << truth.status().ToString();
    long long seen = 0, lit = 0, near_edge = 0;
    int left = cam.width, top = cam.height, right = -1, bottom = -1;  // the board's bounding box
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * cam.width + x;
        if (!std::isfinite(truth->depth[i])) continue;
        ++seen;
        lit += truth->valid[i];
        left = std::min(left, x), right = std::max(right, x), top = std::min(top, y), bottom = std::max(bottom, y);
        for (int c = 0; c < 4; ++c) reach[c] = std::min(reach[c], std::max(std::abs(x - corner_x[c]), std::abs(y - corner_y[c])));
        near_edge += x < kMarginPixels || y < kMarginPixels || x >= cam.width - kMarginPixels ||
                     y >= cam.height - kMarginPixels;
      }
    EXPECT_GT(seen, 20000);
    EXPECT_EQ(lit, seen) << "the projector must light the whole board";
    EXPECT_EQ(near_edge, 0) << "the board must stay " << kMarginPixels << " pixels inside the image";

    // The corners OpenCV finds in a white capture, against the projection of the board's geometry.
    auto images = (*rig)->Capture("t", white, {PatternAxis::kColumns, pose});
    ASSERT_TRUE(images.ok()) << images.status().ToString();
    const CameraImage& image = (*images)[0];
    cv::Mat gray(image.height, image.width, CV_8U);
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x)
        gray.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(
            std::lround(image.pixels[static_cast<std::size_t>(y) * image.width + x] * 255.0f));
    // Only the board and its surroundings are enlarged (SB's time grows with the pixels).
    const cv::Rect board_box = cv::Rect(cv::Point(left - kMarginPixels, top - kMarginPixels),
                                        cv::Point(right + kMarginPixels + 1, bottom + kMarginPixels + 1)) &
                               cv::Rect(0, 0, cam.width, cam.height);
    cv::Mat doubled;
    cv::resize(gray(board_box), doubled, cv::Size(), kUpsample, kUpsample, cv::INTER_LINEAR);
    std::vector<cv::Point2f> found;
    ASSERT_TRUE(cv::findChessboardCornersSB(doubled, inner, found, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY))
        << "no chessboard found";
    ASSERT_EQ(found.size(), static_cast<std::size_t>(inner.area()));
    // Back to the frame's pixels (centres at integers in both: x = (x2 + 0.5) / 2 - 0.5 + the box's x).
    for (cv::Point2f& corner : found)
      corner = {(corner.x + 0.5f) / kUpsample - 0.5f + static_cast<float>(board_box.x),
                (corner.y + 0.5f) / kUpsample - 0.5f + static_cast<float>(board_box.y)};
    std::vector<cv::Point2d> expected;
    for (int j = 1; j < chess.squares[1]; ++j)
      for (int i = 1; i < chess.squares[0]; ++i) {
        const cv::Point3d p = PlaceOnBoard(placed, (i - 0.5 * chess.squares[0]) * chess.square,
                                           (j - 0.5 * chess.squares[1]) * chess.square);
        expected.emplace_back(cam.fx * p.x / p.z + cx, cam.fy * p.y / p.z + cy);
      }
    std::set<std::size_t> matched;
    double sum = 0, pose_worst = 0;
    for (const cv::Point2f& corner : found) {
      std::size_t nearest = 0;
      double best = 1e300;
      for (std::size_t e = 0; e < expected.size(); ++e) {
        const double distance = std::hypot(corner.x - expected[e].x, corner.y - expected[e].y);
        if (distance < best) best = distance, nearest = e;
      }
      matched.insert(nearest);
      sum += best;
      pose_worst = std::max(pose_worst, best);
    }
    EXPECT_EQ(matched.size(), expected.size()) << "every found corner is a different true corner";
    EXPECT_LT(pose_worst, 0.15);
    worst = std::max(worst, pose_worst);
    std::printf("[%s pose %d] z %.2f m, %lld board pixels, corner error mean %.3f px, max %.3f px\n",
                GetParam().c_str(), pose, placed.center[2], seen, sum / found.size(), pose_worst);
  }
  std::printf("[%s] worst corner error over all poses %.3f px\n", GetParam().c_str(), worst);
  for (int c = 0; c < 4; ++c)
    EXPECT_LT(reach[c], 3 * kMarginPixels) << "the poses together reach image corner " << c;
}

INSTANTIATE_TEST_SUITE_P(Presets, CalibPreset, ::testing::Values("calib", "calib_real"),
                         [](const auto& test_info) { return test_info.param; });

}  // namespace
}  // namespace calib_presets_test
}  // namespace sltune::devices::sim
