// The whole procedure on the synthetic rig: decoded maps of ten board poses
// -> FindProjectorCorners -> Calibrate -> Triangulate a plane with the
// fitted calibration, scored in millimetres against the truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "sltune/scan/calibration.h"
#include "sltune/scan/calibration_json.h"
#include "sltune/scan/projector_corners.h"
#include "sltune/scan/triangulation.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace pipeline_test {

struct PipelineResult {
  Calibration calibration;
  double median_mm = 0, p95_mm = 0, worst_mm = 0;
};

// Observes `poses` through decoded maps, calibrates, writes and reads the
// file, and triangulates a plane at 0.8-1.1 m whose exact column map comes
// from the true rig.
PipelineResult RunPipeline(const std::vector<testing::BoardPose>& poses, const CalibrationOptions& options) {
  const Calibration rig = testing::VirtualRigCalibration();
  const BoardSpec board;
  testing::Gaussian noise(31);
  std::vector<PoseObservation> observations;
  for (const testing::BoardPose& pose : poses) {
    const testing::Maps maps = testing::DecodedBoardMaps(rig, board, pose, 0.1, noise);  // 0.1 column decoding noise
    // Camera corners as the detector finds tilted ones: 0.06 px rms.
    std::vector<cv::Point2f> camera = testing::ProjectIntoCamera(rig, testing::CornersInCamera(board, pose));
    for (cv::Point2f& p : camera) p += cv::Point2f(static_cast<float>(noise(0.043)), static_cast<float>(noise(0.043)));
    const auto projector = FindProjectorCorners(camera, maps.columns, maps.rows);
    EXPECT_TRUE(projector.ok()) << projector.status().ToString();
    if (!projector.ok()) return {};
    EXPECT_EQ(projector->found, board.corner_count());
    observations.push_back({camera, projector->points});
  }
  const auto fit = Calibrate(observations, board, {640, 480}, {1024, 768}, options);
  EXPECT_TRUE(fit.ok()) << fit.status().ToString();
  if (!fit.ok()) return {};
  // Through the file, as a scanner would get it.
  const auto calibration = CalibrationFromJson(CalibrationToJson(*fit));
  EXPECT_TRUE(calibration.ok()) << calibration.status().ToString();
  if (!calibration.ok()) return {};

  const cv::Vec3d normal(-0.3, 0.1, -1.0), on_plane(0.0, 0.0, 0.9);
  std::vector<float> columns(640 * 480, NAN);
  std::vector<double> truth(640 * 480, NAN);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const cv::Vec3d ray = testing::PinholeRay(rig.camera, x, y);
      const cv::Vec3d point = (normal.dot(on_plane) / normal.dot(ray)) * ray;
      const cv::Point2d uv = testing::PinholeProjector(rig, point);
      if (uv.x < 0 || uv.x > 1023 || uv.y < -0.5 || uv.y > 767.5) continue;
      columns[y * 640 + x] = static_cast<float>(uv.x);
      truth[y * 640 + x] = point[2];
    }
  }
  const auto map = Triangulate(*calibration, columns, 640, 480);
  EXPECT_TRUE(map.ok()) << map.status().ToString();
  if (!map.ok()) return {};
  std::vector<double> errors_mm;
  for (std::size_t k = 0; k < map->points.size(); ++k)
    errors_mm.push_back(1000.0 * std::abs(map->points[k].z - truth[map->pixel_index[k]]));
  EXPECT_GT(errors_mm.size(), 250000u);
  std::sort(errors_mm.begin(), errors_mm.end());
  PipelineResult result;
  result.calibration = *calibration;
  result.median_mm = errors_mm[errors_mm.size() / 2];
  result.p95_mm = errors_mm[errors_mm.size() * 95 / 100];
  result.worst_mm = errors_mm.back();
  const Calibration& c = result.calibration;
  std::printf("%zu poses%s: focal camera %.3f / %.3f, projector %.3f / %.3f, baseline %+.4f mm, k1 k2 camera %.5f "
              "%.5f projector %.5f %.5f; plane depth error median %.3f mm, 95%% %.3f mm, worst %.3f mm\n",
              poses.size(), options.fix_tangential ? " (fix_tangential)" : "", c.camera.fx(), c.camera.fy(),
              c.projector.fx(), c.projector.fy(), 1000 * (c.baseline_m() - 0.12), c.camera.distortion[0],
              c.camera.distortion[1], c.projector.distortion[0], c.projector.distortion[1], result.median_mm,
              result.p95_mm, result.worst_mm);
  return result;
}

TEST(ScanPipeline, CalibrateFromDecodedMapsThenTriangulate) {
  const BoardSpec board;
  const std::vector<testing::BoardPose> ten = testing::TenBoardPoses(board);
  // The ten poses leave the image corners uncovered, where the fitted
  // distortion then extrapolates; four more boards reach them, as
  // docs/calibration.md asks of a real session.
  std::vector<testing::BoardPose> fourteen = ten;
  fourteen.push_back(testing::PoseAt(board, 20, 20, 0, {-0.20, -0.15, 0.7}));
  fourteen.push_back(testing::PoseAt(board, -20, 20, 0, {-0.20, 0.15, 0.7}));
  fourteen.push_back(testing::PoseAt(board, 20, -20, 0, {0.22, -0.15, 0.7}));
  fourteen.push_back(testing::PoseAt(board, -20, -20, 0, {0.22, 0.15, 0.7}));
  CalibrationOptions fixed_tangential;
  fixed_tangential.fix_tangential = true;
  const PipelineResult ten_result = RunPipeline(ten, {});
  RunPipeline(ten, fixed_tangential);
  const PipelineResult result = RunPipeline(fourteen, {});
  RunPipeline(fourteen, fixed_tangential);
  EXPECT_LT(result.median_mm, 1.0);
  EXPECT_LT(result.p95_mm, 2.0);
  EXPECT_LT(result.worst_mm, ten_result.worst_mm);
}

}  // namespace pipeline_test
}  // namespace sltune::scan
