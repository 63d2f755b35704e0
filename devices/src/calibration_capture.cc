#include "sltune/devices/calibration_capture.h"

#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "sltune/core/ground_truth.h"
#include "sltune/core/shown.h"
#include "sltune/devices/ground_truth.h"

namespace sltune::devices {
namespace {

constexpr int kLitFrames = 4;

// A camera-sized CV_32F map of one axis's cross-validated coordinate, NaN
// where that axis or the other has none (a corner's homography uses only
// pixels that know both).
cv::Mat BothAxesMap(const core::GroundTruth& mine, const core::GroundTruth& other) {
  cv::Mat map(mine.height, mine.width, CV_32F);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int y = 0; y < mine.height; ++y) {
    float* row = map.ptr<float>(y);
    for (int x = 0; x < mine.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * mine.width + x;
      row[x] = (mine.valid[i] && other.valid[i]) ? mine.column[i] : nan;
    }
  }
  return map;
}

}  // namespace

core::Status CalibrationCaptureOptions::Check() const {
  if (core::Status s = board.Check(); !s.ok()) return core::InvalidArgument("board: " + s.message());
  if (core::Status s = projector_corners.Check(); !s.ok())
    return core::InvalidArgument("projector_corners: " + s.message());
  return core::Status::Ok();
}

core::StatusOr<CapturedPose> CaptureCalibrationPose(Rig& rig, std::string_view owner, int scripted_pose,
                                                    const CalibrationCaptureOptions& options,
                                                    const PoseProgress& progress) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  const RigDescription d = rig.Describe();
  if (!d.supports_rows)
    return core::FailedPrecondition("rig " + core::Shown(d.spec, core::kMaxShownRigSpecBytes) +
                                    " cannot project patterns along rows, which calibration needs for the "
                                    "projector's rows (docs/calibration.md)");
  auto step = [&](std::string_view phase) { return progress ? progress(phase) : core::Status::Ok(); };
  CapturedPose out;
  out.scripted_pose = scripted_pose;

  // The lit image first: without the board in view the ~160 ground-truth
  // captures would be wasted.
  SLTUNE_RETURN_IF_ERROR(step("lit image"));
  // The mean of a few white frames: the corners are the calibration's
  // finest measurement, and averaging cuts the camera noise under them.
  const core::PatternSet white(kLitFrames, d.projector_columns, 1.0f);
  auto lit = rig.Capture(owner, white, CaptureOptions{PatternAxis::kColumns, scripted_pose});
  if (!lit.ok()) return lit.status();
  cv::Mat lit_image = cv::Mat::zeros(d.camera_height, d.camera_width, CV_32F);
  for (const CameraImage& image : *lit) {
    const cv::Mat frame(image.height, image.width, CV_32F, const_cast<float*>(image.pixels.data()));
    lit_image += frame / static_cast<float>(kLitFrames);
  }
  auto camera = scan::FindBoardCorners(lit_image, options.board);
  if (!camera.ok()) {
    if (camera.status().code() == core::StatusCode::kInvalidArgument) return camera.status();
    out.failure = camera.status().message();
    return out;
  }
  out.camera_corners = static_cast<int>(camera->size());

  SLTUNE_RETURN_IF_ERROR(step("columns"));
  auto columns = AcquireGroundTruth(rig, owner, core::GroundTruthSpec::Default(d.projector_columns),
                                    CaptureOptions{PatternAxis::kColumns, scripted_pose});
  if (!columns.ok()) return columns.status();
  SLTUNE_RETURN_IF_ERROR(step("rows"));
  auto rows = AcquireGroundTruth(rig, owner, core::GroundTruthSpec::Default(d.projector_rows),
                                 CaptureOptions{PatternAxis::kRows, scripted_pose});
  if (!rows.ok()) return rows.status();
  const cv::Mat column_map = BothAxesMap(*columns, *rows);
  const cv::Mat row_map = BothAxesMap(*rows, *columns);
  for (std::size_t i = 0; i < columns->valid.size(); ++i) out.decoded_pixels += columns->valid[i] && rows->valid[i];

  SLTUNE_RETURN_IF_ERROR(step("corners"));
  auto projector = scan::FindProjectorCorners(*camera, column_map, row_map, options.projector_corners);
  if (!projector.ok()) {
    if (projector.status().code() == core::StatusCode::kInvalidArgument) return projector.status();
    out.failure = projector.status().message();
    return out;
  }
  if (projector->found < static_cast<int>(camera->size())) {
    for (const scan::ProjectorCornerReport& report : projector->reports)
      if (!report.found) {
        out.failure = std::to_string(camera->size() - static_cast<std::size_t>(projector->found)) + " of " +
                      std::to_string(camera->size()) + " corners not decoded in the projector (first: " +
                      report.failure + ")";
        break;
      }
    return out;
  }
  out.observation.camera = std::move(*camera);
  out.observation.projector = projector->points;
  out.found = true;
  return out;
}

}  // namespace sltune::devices
