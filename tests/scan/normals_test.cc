// scan::EstimateNormals on depth maps whose surfaces are known: a tilted
// plane (every normal, edges included), a sphere, two planes at different
// depths (the occlusion edge does not tilt either), and a lone point.
#include "sltune/scan/normals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <optional>

namespace sltune::scan {
namespace {

constexpr int kWidth = 40, kHeight = 30;
constexpr double kF = 50;  // focal length (pixels) of the pinhole that sees the surfaces

// The depth map of `hit` (the ray through pixel (x, y), direction d = ((x -
// cx) / f, (y - cy) / f, 1), meets the surface at t d, or not).
DepthMap MapOf(const std::function<std::optional<double>(const cv::Vec3d&)>& hit, double focal = kF) {
  DepthMap map;
  map.width = kWidth;
  map.height = kHeight;
  map.depth_m.assign(static_cast<std::size_t>(kWidth) * kHeight, NAN);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const cv::Vec3d d((x - kWidth / 2.0) / focal, (y - kHeight / 2.0) / focal, 1.0);
      const std::optional<double> t = hit(d);
      if (!t) continue;
      const cv::Vec3d p = *t * d;
      map.depth_m[static_cast<std::size_t>(y) * kWidth + x] = static_cast<float>(p[2]);
      map.points.emplace_back(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
      map.pixel_index.push_back(y * kWidth + x);
    }
  return map;
}

double AngleDeg(const cv::Point3f& a, const cv::Vec3d& b) {
  const double dot = (a.x * b[0] + a.y * b[1] + a.z * b[2]) / (std::sqrt(a.dot(a)) * cv::norm(b));
  return std::acos(std::clamp(dot, -1.0, 1.0)) * 180.0 / M_PI;
}

// The plane through (0, 0, z0) with normal n (facing the camera: n_z < 0).
std::optional<double> HitPlane(const cv::Vec3d& d, const cv::Vec3d& n, double z0) {
  const double denominator = n.dot(d);
  if (std::abs(denominator) < 1e-12) return std::nullopt;
  return n.dot(cv::Vec3d(0, 0, z0)) / denominator;
}

TEST(Normals, ATiltedPlaneGivesItsNormalEverywhereEdgesIncluded) {
  const cv::Vec3d n = cv::normalize(cv::Vec3d(0.3, -0.2, -1.0));
  const DepthMap map = MapOf([&](const cv::Vec3d& d) { return HitPlane(d, n, 1.0); });
  auto normals = EstimateNormals(map);
  ASSERT_TRUE(normals.ok()) << normals.status().ToString();
  ASSERT_EQ(normals->size(), map.points.size());
  for (std::size_t i = 0; i < normals->size(); ++i) {
    EXPECT_NEAR(std::sqrt((*normals)[i].dot((*normals)[i])), 1.0, 1e-5) << i;
    EXPECT_LT(AngleDeg((*normals)[i], n), 0.05) << "pixel " << map.pixel_index[i];
  }
}

TEST(Normals, ASphereGivesItsRadialNormalsFacingTheCamera) {
  // Seen close up (the cap within about 30 degrees of the axis, 6.7 mm between
  // pixels on a 250 mm radius): central differences everywhere inside the image.
  const cv::Vec3d centre(0.02, -0.01, 1.25);
  const double radius = 0.25;
  const DepthMap map = MapOf([&](const cv::Vec3d& d) -> std::optional<double> {
    // |t d - c|^2 = r^2, the near root.
    const double a = d.dot(d), b = -2 * d.dot(centre), c = centre.dot(centre) - radius * radius;
    const double disc = b * b - 4 * a * c;
    if (disc < 0) return std::nullopt;
    return (-b - std::sqrt(disc)) / (2 * a);
  }, 150);
  ASSERT_EQ(map.points.size(), static_cast<std::size_t>(kWidth * kHeight));
  auto normals = EstimateNormals(map);
  ASSERT_TRUE(normals.ok()) << normals.status().ToString();
  int checked = 0;
  double worst_inside = 0, worst_border = 0;
  for (std::size_t i = 0; i < normals->size(); ++i) {
    const cv::Point3f& p = map.points[i];
    const cv::Vec3d radial = cv::normalize(cv::Vec3d(p.x, p.y, p.z) - centre);
    const cv::Point3f& n = (*normals)[i];
    ASSERT_GT(n.dot(n), 0) << "pixel " << map.pixel_index[i];
    EXPECT_LT(n.x * p.x + n.y * p.y + n.z * p.z, 0) << "faces the camera";
    // Central differences inside the image; one-sided on its border, whose
    // error is of the order of half the angle between neighbours (1.5 degrees
    // here), along both axes at the corners.
    const int x = map.pixel_index[i] % kWidth, y = map.pixel_index[i] / kWidth;
    const bool border = x == 0 || y == 0 || x == kWidth - 1 || y == kHeight - 1;
    double& worst = border ? worst_border : worst_inside;
    worst = std::max(worst, AngleDeg(n, radial));
    ++checked;
  }
  EXPECT_EQ(checked, kWidth * kHeight);
  std::printf("sphere normals: worst %.3f degrees inside, %.3f on the border\n", worst_inside, worst_border);
  EXPECT_LT(worst_inside, 0.3);
  EXPECT_LT(worst_border, 2.0);
}

TEST(Normals, AnOcclusionEdgeDoesNotTiltTheNormalsOnEitherSide) {
  const cv::Vec3d front(0, 0, -1), back = cv::normalize(cv::Vec3d(0.2, 0, -1));
  const DepthMap map = MapOf([&](const cv::Vec3d& d) {
    return d[0] < 0 ? HitPlane(d, front, 1.0) : HitPlane(d, back, 1.5);  // left near, right far
  });
  auto normals = EstimateNormals(map);
  ASSERT_TRUE(normals.ok()) << normals.status().ToString();
  for (std::size_t i = 0; i < normals->size(); ++i) {
    const bool left = map.points[i].x < 0;
    EXPECT_LT(AngleDeg((*normals)[i], left ? front : back), 0.05) << "pixel " << map.pixel_index[i];
  }
}

TEST(Normals, APointWithoutNeighboursHasNone) {
  DepthMap map = MapOf([](const cv::Vec3d& d) -> std::optional<double> {
    if (std::abs(d[0]) > 0.011 || std::abs(d[1]) > 0.011) return std::nullopt;  // pixels (20, 15) only
    return 1.0;
  });
  ASSERT_EQ(map.points.size(), 1u);
  auto normals = EstimateNormals(map);
  ASSERT_TRUE(normals.ok());
  EXPECT_EQ((*normals)[0], cv::Point3f(0, 0, 0));
  NormalOptions bad;
  bad.max_depth_step = 0;
  EXPECT_EQ(EstimateNormals(map, bad).status().message(), "max_depth_step must be in (0, 1], got 0");
  map.pixel_index[0] = kWidth * kHeight;
  EXPECT_EQ(EstimateNormals(map).status().code(), core::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sltune::scan
