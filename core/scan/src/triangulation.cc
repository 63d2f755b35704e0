// Triangulate: ray / column-plane intersection, then Newton on the projector's
// distortion. The formulas are SCANNING.md's; the names follow it (n_p, n_c,
// r, t).
#include "sltune/scan/triangulation.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "sltune/core/parallel.h"
#include "sltune/core/range_check.h"

namespace sltune::scan {

core::Status TriangulationOptions::Check() const {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("min_cos_incidence", min_cos_incidence, kMinCosIncidenceRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("newton_steps", newton_steps, kNewtonStepsRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("min_depth_m", min_depth_m, kDepthRange));
  return core::CheckInRange("max_depth_m", max_depth_m, core::RealRange{min_depth_m, kDepthRange.hi, true, false});
}

namespace {

// The projection of a projector-frame point with OpenCV's distortion model,
// and d(u)/d(x', y') of the normalised coordinates x' = X / Z, y' = Y / Z.
struct DistortedProjection {
  double u = 0, v = 0;
  double du_dx = 0, du_dy = 0;
};

DistortedProjection ProjectDistorted(const DeviceIntrinsics& device, double x, double y) {
  const auto& [k1, k2, p1, p2, k3] = device.distortion;
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dradial_dr2 = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
  const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
  DistortedProjection p;
  p.u = device.fx() * xd + device.cx();
  p.v = device.fy() * yd + device.cy();
  p.du_dx = device.fx() * (radial + 2.0 * x * x * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x);
  p.du_dy = device.fx() * (2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y);
  return p;
}

bool HasDistortion(const DeviceIntrinsics& device) {
  for (double k : device.distortion)
    if (k != 0.0) return true;
  return false;
}

// Each pixel's fate, written by the parallel rows, counted in order after.
enum class PixelOutcome : std::uint8_t {
  kUndecided,
  kPoint,
  kGrazing,
  kBehind,
  kOutOfRange,
  kOutsideProjector,
  kUnconverged,
};

// What every pixel shares: the calibration's pieces in the forms the formulas use.
struct Geometry {
  const Calibration& calibration;
  const TriangulationOptions& options;
  cv::Matx33d R;  // X_p = R X_c + T
  cv::Vec3d T;
  bool newton = false;
  double max_column = 0, max_row = 0;  // the projector's frame ends, N - 0.5 and R - 0.5
};

// One decoded pixel: ray r (undistorted, z = 1) and column u to a point.
PixelOutcome SolvePixel(const Geometry& g, const cv::Vec3d& ray, double u, cv::Vec3d* point) {
  const DeviceIntrinsics& projector = g.calibration.projector;
  // The plane of column u, planar model: n_p = (1, 0, -(u - cx_p) / fx_p)
  // through the projector's centre; in camera coordinates n_c . X + n_p . T = 0.
  const cv::Vec3d n_p(1.0, 0.0, -(u - projector.cx()) / projector.fx());
  const cv::Vec3d n_c = g.R.t() * n_p;
  const double n_c_dot_r = n_c.dot(ray);
  if (std::abs(n_c_dot_r) < g.options.min_cos_incidence * cv::norm(n_c) * cv::norm(ray)) return PixelOutcome::kGrazing;
  double t = -n_p.dot(g.T) / n_c_dot_r;
  if (!(t > 0.0)) return PixelOutcome::kBehind;

  if (g.newton) {
    // f(t) = u(project_with_distortion(t r)) - u; X_p(t) = t a + T, a = R r.
    const cv::Vec3d a = g.R * ray;
    double error = std::numeric_limits<double>::infinity();
    for (int step = 0; step < g.options.newton_steps; ++step) {
      const cv::Vec3d p = t * a + g.T;
      if (!(p[2] > 0.0)) return PixelOutcome::kBehind;
      const DistortedProjection proj = ProjectDistorted(projector, p[0] / p[2], p[1] / p[2]);
      error = proj.u - u;
      if (std::abs(error) < 1e-3 * kNewtonToleranceColumns) break;
      const double dx_dt = (a[0] * p[2] - p[0] * a[2]) / (p[2] * p[2]);
      const double dy_dt = (a[1] * p[2] - p[1] * a[2]) / (p[2] * p[2]);
      const double du_dt = proj.du_dx * dx_dt + proj.du_dy * dy_dt;
      if (!(std::abs(du_dt) > 0.0)) return PixelOutcome::kUnconverged;
      t -= error / du_dt;
      if (!(t > 0.0)) return PixelOutcome::kBehind;
    }
    const cv::Vec3d p = t * a + g.T;
    if (!(p[2] > 0.0)) return PixelOutcome::kBehind;
    const DistortedProjection proj = ProjectDistorted(projector, p[0] / p[2], p[1] / p[2]);
    if (!(std::abs(proj.u - u) <= kNewtonToleranceColumns)) return PixelOutcome::kUnconverged;
  }

  *point = t * ray;
  const cv::Vec3d p = g.R * *point + g.T;
  if (!(p[2] > 0.0)) return PixelOutcome::kBehind;
  if ((*point)[2] < g.options.min_depth_m || (*point)[2] > g.options.max_depth_m) return PixelOutcome::kOutOfRange;
  const double v = g.newton ? ProjectDistorted(projector, p[0] / p[2], p[1] / p[2]).v
                            : projector.fy() * p[1] / p[2] + projector.cy();
  if (!(v >= -0.5 && v <= g.max_row)) return PixelOutcome::kOutsideProjector;
  return PixelOutcome::kPoint;
}

}  // namespace

cv::Point2d ProjectToProjector(const Calibration& calibration, const cv::Vec3d& camera_point) {
  const cv::Vec3d p = calibration.R * camera_point + calibration.T;
  if (!(p[2] > 0.0)) return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  const DistortedProjection proj = ProjectDistorted(calibration.projector, p[0] / p[2], p[1] / p[2]);
  return {proj.u, proj.v};
}

core::StatusOr<DepthMap> Triangulate(const Calibration& calibration, const std::vector<float>& column_map, int width,
                                     int height, const TriangulationOptions& options) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(calibration.Check());
  if (width != calibration.camera.width || height != calibration.camera.height) {
    return core::InvalidArgument("the column map's size (" + std::to_string(width) + " x " + std::to_string(height) +
                                 ") must be the calibrated camera's (" + std::to_string(calibration.camera.width) +
                                 " x " + std::to_string(calibration.camera.height) + ")");
  }
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (column_map.size() != pixels) {
    return core::InvalidArgument("column_map must hold width x height = " + std::to_string(pixels) + " values, got " +
                                 std::to_string(column_map.size()));
  }

  const Geometry geometry{calibration,
                          options,
                          calibration.R,
                          calibration.T,
                          options.newton_steps > 0 && HasDistortion(calibration.projector),
                          calibration.projector.width - 0.5,
                          calibration.projector.height - 0.5};
  const cv::Mat camera_matrix(calibration.camera.matrix);
  const cv::Mat camera_distortion(1, 5, CV_64F, const_cast<double*>(calibration.camera.distortion.data()));
  // undistortPoints' default 5 iterations leave ~0.01 px at a wide lens's
  // edge; iterate to 1e-10 px instead (it stops early when there is none).
  const cv::TermCriteria undistort_criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-10);

  DepthMap map;
  map.width = width;
  map.height = height;
  map.depth_m.assign(pixels, std::numeric_limits<float>::quiet_NaN());
  std::vector<PixelOutcome> outcomes(pixels, PixelOutcome::kUndecided);
  std::vector<cv::Vec3d> solved(pixels);
  // One row per task: a row's undistortPoints call is the unit of work.
  core::ParallelFor(cv::Range(0, height), [&](const cv::Range& rows) {
    std::vector<cv::Point2d> distorted, undistorted;
    std::vector<int> columns_x;
    for (int y = rows.start; y < rows.end; ++y) {
      distorted.clear();
      columns_x.clear();
      for (int x = 0; x < width; ++x) {
        const float u = column_map[static_cast<std::size_t>(y) * width + x];
        if (!(u >= -0.5f && u <= geometry.max_column)) continue;  // NaN too
        distorted.emplace_back(x, y);
        columns_x.push_back(x);
      }
      if (distorted.empty()) continue;
      cv::undistortPoints(distorted, undistorted, camera_matrix, camera_distortion, cv::noArray(), cv::noArray(),
                          undistort_criteria);
      for (std::size_t i = 0; i < columns_x.size(); ++i) {
        const std::size_t index = static_cast<std::size_t>(y) * width + columns_x[i];
        const cv::Vec3d ray(undistorted[i].x, undistorted[i].y, 1.0);
        cv::Vec3d point;
        outcomes[index] = SolvePixel(geometry, ray, column_map[index], &point);
        if (outcomes[index] == PixelOutcome::kPoint) {
          solved[index] = point;
          map.depth_m[index] = static_cast<float>(point[2]);
        }
      }
    }
  });

  TriangulationCounts& counts = map.counts;
  for (std::size_t index = 0; index < pixels; ++index) {
    switch (outcomes[index]) {
      case PixelOutcome::kUndecided: ++counts.undecided; continue;
      case PixelOutcome::kPoint:
        map.points.emplace_back(static_cast<float>(solved[index][0]), static_cast<float>(solved[index][1]),
                                static_cast<float>(solved[index][2]));
        map.pixel_index.push_back(static_cast<int>(index));
        ++counts.points;
        break;
      case PixelOutcome::kGrazing: ++counts.grazing; break;
      case PixelOutcome::kBehind: ++counts.behind; break;
      case PixelOutcome::kOutOfRange: ++counts.out_of_range; break;
      case PixelOutcome::kOutsideProjector: ++counts.outside_projector; break;
      case PixelOutcome::kUnconverged: ++counts.unconverged; break;
    }
    ++counts.decoded;
  }
  return map;
}

}  // namespace sltune::scan
