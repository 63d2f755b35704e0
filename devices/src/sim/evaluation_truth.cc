#include "sltune/devices/sim/evaluation_truth.h"

#include <cmath>
#include <limits>

#include "geometry.h"

namespace sltune::devices::sim {

SimTruth MaskedToValid(SimTruth truth) {
  constexpr float kNone = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < truth.valid.size(); ++i) {
    if (truth.valid[i]) continue;
    if (i < truth.column.size()) truth.column[i] = kNone;
    if (i < truth.row.size()) truth.row[i] = kNone;
    if (i < truth.depth.size()) truth.depth[i] = kNone;
  }
  return truth;
}

core::StatusOr<SimTruth> ValidTruthOf(const Rig& rig, int pose) {
  auto truth = TruthOf(rig, pose);
  if (!truth.ok()) return truth.status();
  return MaskedToValid(std::move(*truth));
}

scan::Calibration TrueCalibration(const Scene& scene, const scan::BoardSpec& board) {
  const CameraModel& c = scene.camera;
  const ProjectorModel& p = scene.projector;
  scan::Calibration out;
  out.board = board;
  out.camera.width = c.width;
  out.camera.height = c.height;
  out.camera.matrix = cv::Matx33d(c.fx, 0, c.cx.value_or(0.5 * (c.width - 1)), 0, c.fy,
                                  c.cy.value_or(0.5 * (c.height - 1)), 0, 0, 1);
  out.projector.width = p.columns;
  out.projector.height = p.rows;
  out.projector.matrix = cv::Matx33d(p.fx, 0, p.cx.value_or(0.5 * (p.columns - 1)), 0, p.fy,
                                     p.cy.value_or(0.5 * (p.rows - 1)), 0, 0, 1);
  // The scene gives the projector-to-camera rotation R_pc (the renderer's) and
  // the projector's centre q in the camera frame; OpenCV's X_p = R X_c + T has
  // R = R_pc^T and T = -R_pc^T q.
  const internal::M3 r_pc = internal::RotationFromDegrees(p.rotation_deg);
  const internal::V3 t = r_pc.TransposeTimes(internal::V3(p.position));
  for (int row = 0; row < 3; ++row)
    for (int column = 0; column < 3; ++column)
      out.R(row, column) = r_pc.m[static_cast<std::size_t>(3 * column + row)];
  out.T = cv::Vec3d(-t.x, -t.y, -t.z);
  return out;
}

}  // namespace sltune::devices::sim
