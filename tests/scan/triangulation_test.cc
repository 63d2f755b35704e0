// Triangulate on synthetic column maps: a tilted plane and a sphere in front
// of the synthetic rig, each camera pixel's true point found by ray casting
// here, its column by projecting that point into the projector.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <opencv2/calib3d.hpp>

#include "sltune/scan/triangulation.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace triangulation_test {

// A surface: the camera-frame point where the ray (z = 1) meets it, if any.
using Surface = std::function<bool(const cv::Vec3d& ray, cv::Vec3d* point)>;

Surface Plane(cv::Vec3d point_on, cv::Vec3d normal) {
  return [=](const cv::Vec3d& ray, cv::Vec3d* point) {
    const double t = normal.dot(point_on) / normal.dot(ray);
    if (!(t > 0)) return false;
    *point = t * ray;
    return true;
  };
}

Surface Sphere(cv::Vec3d centre, double radius) {
  return [=](const cv::Vec3d& ray, cv::Vec3d* point) {
    const double a = ray.dot(ray), b = -2.0 * ray.dot(centre), c = centre.dot(centre) - radius * radius;
    const double discriminant = b * b - 4 * a * c;
    if (discriminant < 0) return false;
    const double t = (-b - std::sqrt(discriminant)) / (2 * a);
    if (!(t > 0)) return false;
    *point = t * ray;
    return true;
  };
}

struct Scene {
  std::vector<float> columns;  // the column map
  std::vector<double> depth;   // true camera z, NaN where no surface is seen or lit
};

// The camera's undistorted ray of every pixel (cv::undistortPoints to 1e-12,
// for a camera with distortion; checked by projecting back).
std::vector<cv::Vec3d> CameraRays(const DeviceIntrinsics& camera) {
  std::vector<cv::Point2d> pixels, undistorted;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) pixels.emplace_back(x, y);
  const cv::Mat distortion(1, 5, CV_64F, const_cast<double*>(camera.distortion.data()));
  cv::undistortPoints(pixels, undistorted, cv::Mat(camera.matrix), distortion, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-14));
  std::vector<cv::Vec3d> rays;
  for (const cv::Point2d& p : undistorted) rays.emplace_back(p.x, p.y, 1.0);
  return rays;
}

// The scene's column map: each pixel's true point projected into the
// projector (cv::projectPoints, with the projector's distortion); NaN where
// the point is outside the projector's frame.
Scene Render(const Calibration& rig, const Surface& surface) {
  const std::vector<cv::Vec3d> rays = CameraRays(rig.camera);
  Scene scene;
  scene.columns.assign(rays.size(), NAN);
  scene.depth.assign(rays.size(), NAN);
  std::vector<cv::Point3d> points;
  std::vector<std::size_t> where;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    cv::Vec3d p;
    if (!surface(rays[i], &p)) continue;
    points.emplace_back(p[0], p[1], p[2]);
    where.push_back(i);
  }
  // In double: ProjectIntoProjector's floats would cost 1e-4 column.
  cv::Vec3d rvec;
  cv::Rodrigues(rig.R, rvec);
  std::vector<cv::Point2d> uv_double;
  cv::projectPoints(points, rvec, rig.T, cv::Mat(rig.projector.matrix),
                    cv::Mat(1, 5, CV_64F, const_cast<double*>(rig.projector.distortion.data())), uv_double);
  for (std::size_t k = 0; k < where.size(); ++k) {
    const cv::Vec3d p_projector = rig.R * cv::Vec3d(points[k].x, points[k].y, points[k].z) + rig.T;
    if (p_projector[2] <= 0) continue;
    const cv::Point2d& q = uv_double[k];
    if (q.x < 0 || q.x > rig.projector.width - 1 || q.y < -0.5 || q.y > rig.projector.height - 0.5) continue;
    scene.columns[where[k]] = static_cast<float>(q.x);
    scene.depth[where[k]] = points[k].z;
  }
  return scene;
}

struct DepthErrors {
  double worst_mm = 0.0;
  long long compared = 0;
};

DepthErrors Compare(const DepthMap& map, const Scene& scene) {
  DepthErrors e;
  for (std::size_t k = 0; k < map.points.size(); ++k) {
    const int i = map.pixel_index[k];
    EXPECT_FALSE(std::isnan(scene.depth[i])) << "a point where the scene has none, pixel " << i;
    EXPECT_EQ(map.depth_m[i], map.points[k].z);
    e.worst_mm = std::max(e.worst_mm, 1000.0 * std::abs(map.points[k].z - scene.depth[i]));
    ++e.compared;
  }
  return e;
}

void ExpectCountsAddUp(const DepthMap& map) {
  const TriangulationCounts& c = map.counts;
  EXPECT_EQ(c.decoded + c.undecided, static_cast<long long>(map.width) * map.height);
  EXPECT_EQ(c.decoded, c.points + c.grazing + c.behind + c.out_of_range + c.outside_projector + c.unconverged);
  EXPECT_EQ(c.points, static_cast<long long>(map.points.size()));
  EXPECT_EQ(map.points.size(), map.pixel_index.size());
}

const Surface kTiltedPlane = Plane({0.0, 0.0, 0.9}, {-0.3, 0.1, -1.0});
const Surface kBall = Sphere({0.02, -0.01, 0.85}, 0.2);

TEST(ScanTriangulation, PlaneAndSphereToAHundredthOfAMillimetre) {
  const Calibration rig = testing::VirtualRigCalibration();
  for (const auto& [surface, name] : {std::pair{kTiltedPlane, "plane"}, std::pair{kBall, "sphere"}}) {
    const Scene scene = Render(rig, surface);
    const auto start = std::chrono::steady_clock::now();
    const auto map = Triangulate(rig, scene.columns, 640, 480);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(map.ok()) << map.status().ToString();
    ExpectCountsAddUp(*map);
    const DepthErrors e = Compare(*map, scene);
    long long lit = 0;
    for (double d : scene.depth) lit += !std::isnan(d);
    std::printf("%s: %lld points of %lld lit pixels, worst depth error %.6f mm, %.1f ms (undecided %lld, grazing %lld)\n",
                name, map->counts.points, lit, e.worst_mm, ms, map->counts.undecided, map->counts.grazing);
    EXPECT_EQ(map->counts.points, lit);
    EXPECT_LT(e.worst_mm, 0.01);
  }
}

TEST(ScanTriangulation, NewtonUndoesProjectorDistortionThePlaneCannot) {
  Calibration rig = testing::VirtualRigCalibration();
  rig.projector.distortion = {0.05, 0.0, 0.0, 0.0, 0.0};
  for (const auto& [surface, name] : {std::pair{kTiltedPlane, "plane"}, std::pair{kBall, "sphere"}}) {
    const Scene scene = Render(rig, surface);
    TriangulationOptions planar;
    planar.newton_steps = 0;
    const auto plane_only = Triangulate(rig, scene.columns, 640, 480, planar);
    ASSERT_TRUE(plane_only.ok());
    const auto start = std::chrono::steady_clock::now();
    const auto refined = Triangulate(rig, scene.columns, 640, 480);  // 3 Newton steps
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(refined.ok());
    ExpectCountsAddUp(*refined);
    const DepthErrors e_plane = Compare(*plane_only, scene), e_newton = Compare(*refined, scene);
    TriangulationOptions one_step;
    one_step.newton_steps = 1;
    const auto after_one = Triangulate(rig, scene.columns, 640, 480, one_step);
    ASSERT_TRUE(after_one.ok());
    std::printf("%s with projector k1 = 0.05: worst depth error %.3f mm planar, %.6f mm after 3 Newton steps "
                "(%lld points, %lld unconverged, %.1f ms); 1 step: %lld points, %lld unconverged\n",
                name, e_plane.worst_mm, e_newton.worst_mm, refined->counts.points, refined->counts.unconverged, ms,
                after_one->counts.points, after_one->counts.unconverged);
    EXPECT_GT(e_plane.worst_mm, 1.0);
    EXPECT_LT(e_newton.worst_mm, 0.01);
    EXPECT_EQ(refined->counts.unconverged, 0);
  }
}

TEST(ScanTriangulation, CameraDistortionIsUndone) {
  Calibration rig = testing::VirtualRigCalibration();
  rig.camera.distortion = {-0.15, 0.05, 0.001, -0.0005, 0.0};
  rig.projector.distortion = {0.03, -0.01, 0.0, 0.0, 0.0};
  const Scene scene = Render(rig, kTiltedPlane);
  const auto map = Triangulate(rig, scene.columns, 640, 480);
  ASSERT_TRUE(map.ok());
  const DepthErrors e = Compare(*map, scene);
  std::printf("camera k1 = -0.15, projector k1 = 0.03: worst depth error %.6f mm over %lld points\n", e.worst_mm,
              e.compared);
  EXPECT_LT(e.worst_mm, 0.01);
  EXPECT_GT(e.compared, 200000);
}

TEST(ScanTriangulation, CountsEachKindOfRejection) {
  const Calibration rig = testing::VirtualRigCalibration();
  Scene scene = Render(rig, kTiltedPlane);
  // Grazing: the column whose plane holds the pixel's ray (the vanishing
  // point of its direction in the projector), so n_c . r = 0.
  long long grazing = 0, behind = 0;
  for (int x = 200; x < 210; ++x) {
    const int i = 240 * 640 + x;
    const cv::Vec3d a = rig.R * testing::PinholeRay(rig.camera, x, 240);
    scene.columns[i] = static_cast<float>(rig.projector.cx() + rig.projector.fx() * a[0] / a[2]);
    ++grazing;
  }
  // Behind: the column of a point 0.8 m behind the camera on the pixel's ray.
  for (int x = 300; x < 320; ++x) {
    const int i = 100 * 640 + x;
    const cv::Vec3d p = rig.R * (-0.8 * testing::PinholeRay(rig.camera, x, 100)) + rig.T;
    const double u = rig.projector.cx() + rig.projector.fx() * p[0] / p[2];
    ASSERT_TRUE(u >= 0 && u <= 1023) << u;
    scene.columns[i] = static_cast<float>(u);
    ++behind;
  }
  // Undecided: a NaN, and a column beyond the projector.
  scene.columns[5] = NAN;
  scene.columns[6] = 2000.0f;
  long long undecided = 0;
  for (float u : scene.columns) undecided += !(u >= -0.5f && u <= 1023.5f);
  TriangulationOptions options;
  options.max_depth_m = 0.95;  // the plane rises from ~0.75 to ~1.1 m across the image
  const auto map = Triangulate(rig, scene.columns, 640, 480, options);
  ASSERT_TRUE(map.ok());
  ExpectCountsAddUp(*map);
  const TriangulationCounts& c = map->counts;
  std::printf("decoded %lld, points %lld, undecided %lld, grazing %lld, behind %lld, out_of_range %lld, "
              "outside_projector %lld, unconverged %lld\n",
              c.decoded, c.points, c.undecided, c.grazing, c.behind, c.out_of_range, c.outside_projector, c.unconverged);
  EXPECT_EQ(c.undecided, undecided);
  EXPECT_EQ(c.grazing, grazing);
  EXPECT_EQ(c.behind, behind);
  EXPECT_GT(c.out_of_range, 10000);
  for (const cv::Point3f& p : map->points) EXPECT_LE(p.z, 0.95f);
}

TEST(ScanTriangulation, ForwardModelMatchesProjectPoints) {
  Calibration rig = testing::VirtualRigCalibration();
  rig.projector.distortion = {0.05, -0.02, 0.001, -0.0005, 0.01};
  testing::Gaussian draw(9);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < 1000; ++i)
    points.emplace_back(draw(0.3), draw(0.2), 0.5 + 1.5 * draw.Uniform());
  cv::Vec3d rvec;
  cv::Rodrigues(rig.R, rvec);
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, rvec, rig.T, cv::Mat(rig.projector.matrix),
                    cv::Mat(1, 5, CV_64F, rig.projector.distortion.data()), expected);
  double worst = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const cv::Point2d ours = ProjectToProjector(rig, cv::Vec3d(points[i].x, points[i].y, points[i].z));
    worst = std::max(worst, std::hypot(ours.x - expected[i].x, ours.y - expected[i].y));
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_TRUE(std::isnan(ProjectToProjector(rig, cv::Vec3d(0.12, 0, -1)).x));
}

TEST(ScanTriangulation, AllUndecidedAndBadInput) {
  const Calibration rig = testing::VirtualRigCalibration();
  const std::vector<float> nothing(640 * 480, NAN);
  const auto map = Triangulate(rig, nothing, 640, 480);
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->counts.undecided, 640 * 480);
  EXPECT_EQ(map->counts.decoded, 0);
  EXPECT_TRUE(map->points.empty());
  EXPECT_EQ(map->depth_m.size(), 640u * 480u);

  EXPECT_EQ(Triangulate(rig, nothing, 320, 240).status().message(),
            "the column map's size (320 x 240) must be the calibrated camera's (640 x 480)");
  EXPECT_EQ(Triangulate(rig, std::vector<float>(10), 640, 480).status().message(),
            "column_map must hold width x height = 307200 values, got 10");
  EXPECT_EQ(Triangulate(rig, {}, 0, 0).status().message(),
            "the column map's size (0 x 0) must be the calibrated camera's (640 x 480)");
  TriangulationOptions options;
  options.min_depth_m = 2;
  options.max_depth_m = 1;
  EXPECT_EQ(options.Check().message(), "max_depth_m must be in (2, 10000], got 1");
  options = {};
  options.newton_steps = 21;
  EXPECT_EQ(options.Check().message(), "newton_steps must be in [0, 20], got 21");
  options = {};
  options.min_cos_incidence = 1.5;
  EXPECT_EQ(options.Check().message(), "min_cos_incidence must be in [0, 1], got 1.5");
  Calibration singular = rig;
  singular.camera.matrix(0, 0) = 0;
  EXPECT_EQ(Triangulate(singular, nothing, 640, 480).status().message(), "camera.fx must be in (0, 1e+06], got 0");
}

}  // namespace triangulation_test
}  // namespace sltune::scan
