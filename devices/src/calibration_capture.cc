#include "sltune/devices/calibration_capture.h"

#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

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

constexpr float kLitLevelStep = 0.9f;

// The lit image at white level `level`: the mean of kLitFrames frames, and
// per pixel whether any frame reached full scale.
struct LitImage {
  cv::Mat mean;       // CV_32F
  cv::Mat saturated;  // CV_8U, 255 where some frame is at full scale
};

core::StatusOr<LitImage> CaptureLit(Rig& rig, std::string_view owner, int scripted_pose, const RigDescription& d,
                                    float level) {
  const core::PatternSet white(kLitFrames, d.projector_columns, level);
  auto lit = rig.Capture(owner, white, CaptureOptions{PatternAxis::kColumns, scripted_pose});
  if (!lit.ok()) return lit.status();
  LitImage out{cv::Mat::zeros(d.camera_height, d.camera_width, CV_32F),
               cv::Mat::zeros(d.camera_height, d.camera_width, CV_8U)};
  for (const CameraImage& image : *lit) {
    const cv::Mat frame(image.height, image.width, CV_32F, const_cast<float*>(image.pixels.data()));
    out.mean += frame / static_cast<float>(kLitFrames);
    out.saturated |= frame >= 1.0f;
  }
  return out;
}

// Saturated pixels in the corners' bounding box grown by one mean corner
// spacing (the outer corners' fitting windows reach half a square beyond).
long long SaturatedAroundBoard(const LitImage& lit, const std::vector<cv::Point2f>& corners,
                               const scan::BoardSpec& board) {
  double spacing = 0.0;
  int pairs = 0;
  for (int j = 0; j < board.inner_rows; ++j)
    for (int i = 0; i + 1 < board.inner_columns; ++i, ++pairs)
      spacing += cv::norm(corners[static_cast<std::size_t>(j * board.inner_columns + i + 1)] -
                          corners[static_cast<std::size_t>(j * board.inner_columns + i)]);
  const int grow = static_cast<int>(std::ceil(pairs > 0 ? spacing / pairs : 0.0));
  cv::Rect box = cv::boundingRect(corners);
  box = cv::Rect(box.x - grow, box.y - grow, box.width + 2 * grow, box.height + 2 * grow) &
        cv::Rect(0, 0, lit.saturated.cols, lit.saturated.rows);
  return cv::countNonZero(lit.saturated(box));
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
  // Dimmer while the board clips (the header says why).
  std::optional<std::vector<cv::Point2f>> camera;  // the last take's corners that found the board
  for (int take = 0; take <= kMaxLitRetakes; ++take) {
    const float level = take == 0 ? 1.0f : out.lit_level * kLitLevelStep;
    auto lit = CaptureLit(rig, owner, scripted_pose, d, level);
    if (!lit.ok()) return lit.status();
    auto corners = scan::FindBoardCorners(lit->mean, options.board);
    if (!corners.ok()) {
      if (corners.status().code() == core::StatusCode::kInvalidArgument) return corners.status();
      if (!camera) out.failure = corners.status().message();
      break;  // a dimmer take that loses the board keeps the brighter one
    }
    camera = std::move(*corners);
    out.lit_level = level;
    out.lit_saturated_pixels = SaturatedAroundBoard(*lit, *camera, options.board);
    if (out.lit_saturated_pixels == 0) break;
  }
  if (!camera) return out;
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
