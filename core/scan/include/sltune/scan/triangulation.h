// A decoded column map to metric 3D (SCANNING.md, "Triangulation from a
// column map"): each camera pixel's ray, undistorted by cv::undistortPoints,
// meets the plane of its decoded projector column; Newton steps then bend the
// solution onto the column's true (distorted) preimage.
#pragma once

#include <vector>

#include <opencv2/core/types.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/limits.h"

namespace sltune::scan {

struct TriangulationOptions {
  // Reject grazing intersections: |n_c . r| for the unit column-plane normal
  // n_c and the unit camera ray r, the cosine of the angle between ray and
  // normal, which is the sine of the angle between the ray and the column's
  // plane. The depth error grows as 1 / |n_c . r|. In kMinCosIncidenceRange.
  // That angle is the triangulation angle, about b / z for a baseline b at
  // depth z: 0.12 at 1 m on the virtual rig, 0.067 for the `corner` preset
  // (0.2 m at 3 m). So 0.1 would reject all of a plane beyond 1.2 m on the
  // virtual rig (measured: 18% of a plane at 0.75-1.1 m); 0.01 (0.57
  // degrees) rejects only rays that nearly lie in their column's plane.
  double min_cos_incidence = 0.01;
  // Newton steps on u(project_with_distortion(t r)) - u, from the planar
  // solution; 0 keeps the planar one. Skipped when the projector has no
  // distortion (the plane is then exact). In kNewtonStepsRange.
  int newton_steps = 3;
  // Camera-frame z kept; in kDepthRange, min_depth_m < max_depth_m. The
  // default maximum keeps every depth inside a 16-bit millimetre PNG.
  double min_depth_m = 0.05;
  double max_depth_m = 20.0;

  core::Status Check() const;
};

// Every camera pixel lands in exactly one of: unlit, undecided, or decoded;
// and a decoded pixel in exactly one of points, grazing, behind,
// out_of_range, outside_projector, unconverged. Triangulate itself never
// counts a pixel unlit: a scan (devices/scan_pipeline.h) moves the pixels its
// lit mask (core/lit_mask.h) refused from undecided to unlit.
struct TriangulationCounts {
  long long decoded = 0;       // a finite column inside the projector's [-0.5, N - 0.5]
  long long points = 0;        // triangulated and kept
  long long undecided = 0;     // NaN, or a column outside the projector
  long long unlit = 0;         // the projector did not light the pixel (a scan's lit mask)
  long long inconsistent = 0;  // its column disagreed with its neighbours' (a scan's neighbourhood check)
  long long grazing = 0;       // |n_c . r| < min_cos_incidence
  long long behind = 0;        // behind the camera or the projector (t <= 0, or projector z <= 0)
  long long out_of_range = 0;  // camera z outside [min_depth_m, max_depth_m]
  // The point projects outside the projector's rows [-0.5, R - 0.5]: no
  // projector light reached it, so its column was mis-decoded.
  long long outside_projector = 0;
  // Newton left more than kNewtonToleranceColumns of column error.
  long long unconverged = 0;
};

// Newton's convergence test (projector columns): at 1 m with a 0.1 m baseline
// and f_p = 850 this is about 1 micrometre of depth.
inline constexpr double kNewtonToleranceColumns = 1e-4;

struct DepthMap {
  int width = 0, height = 0;
  std::vector<float> depth_m;          // width x height, row-major, camera z (m), NaN = none
  std::vector<cv::Point3f> points;     // camera frame (m), in row-major pixel order
  std::vector<int> pixel_index;        // y * width + x of each point
  TriangulationCounts counts;
};

// `column_map`: width x height, row-major, the decoded projector column of
// each camera pixel (NaN = undecided); width and height must be the camera's
// of `calibration`, which must pass Calibration::Check(). Errors:
// INVALID_ARGUMENT for bad options, a bad calibration, or sizes that do not
// match. Rows run in parallel (cv::parallel_for_); the result does not depend
// on the number of threads. Cost, measured for 640 x 480 fully decoded
// (tests/scan/triangulation_test.cc): see docs/calibration.md.
core::StatusOr<DepthMap> Triangulate(const Calibration& calibration, const std::vector<float>& column_map, int width,
                                     int height, const TriangulationOptions& options = {});

// Where camera-frame point `camera_point` lands in the projector: (u, v) with
// the projector's distortion, OpenCV's model as cv::projectPoints computes it
// (our own evaluation: Newton needs it per pixel, with its derivative); NaN
// when the point is not in front of the projector. Exposed for the tests,
// which compare it with cv::projectPoints.
cv::Point2d ProjectToProjector(const Calibration& calibration, const cv::Vec3d& camera_point);

}  // namespace sltune::scan
