// AssessPose: what a candidate pose would add to the poses so far (the
// interactive calibration loop's "keep this one?").
#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "pose_points.h"
#include "sltune/core/range_check.h"
#include "sltune/scan/calibration.h"

namespace sltune::scan {

core::Status PoseContributionOptions::Check() const {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("same_tilt_deg", same_tilt_deg, kSameTiltRange));
  return core::CheckInRange("min_new_area", min_new_area, kMinNewAreaRange);
}

namespace {

using internal::PosePoints;

// Coverage is counted on a mask a quarter of the image's size a side: the
// fractions are percentages, and a 4 x 4 cell is far below a board's size.
constexpr int kCoverageCell = 4;

cv::Mat CoverageMask(cv::Size image_size) {
  return cv::Mat::zeros((image_size.height + kCoverageCell - 1) / kCoverageCell,
                        (image_size.width + kCoverageCell - 1) / kCoverageCell, CV_8U);
}

// The board's area in `mask`: the convex hull of its corners.
void FillBoard(const std::vector<cv::Point2f>& corners, cv::Mat* mask) {
  std::vector<cv::Point2f> hull;
  cv::convexHull(corners, hull);
  std::vector<cv::Point> cells;
  // Corners far outside the image (a wild detection) are clamped first, so
  // the conversion to int cannot overflow; fillConvexPoly clips the rest.
  const auto cell = [](float v) { return static_cast<int>(std::lround(std::clamp(v, -1e6f, 1e6f) / kCoverageCell)); };
  for (const cv::Point2f& p : hull) cells.emplace_back(cell(p.x), cell(p.y));
  cv::fillConvexPoly(*mask, cells, cv::Scalar(255));
}

double Fraction(const cv::Mat& mask) { return static_cast<double>(cv::countNonZero(mask)) / static_cast<double>(mask.total()); }

// Coverage of the earlier poses, and what the candidate adds to it.
void MeasureCoverage(const std::vector<PosePoints>& earlier, const PosePoints& candidate, cv::Size image_size,
                     bool projector, double* coverage, double* new_area) {
  cv::Mat covered = CoverageMask(image_size);
  for (const PosePoints& pose : earlier) FillBoard(projector ? pose.projector : pose.camera, &covered);
  cv::Mat board = CoverageMask(image_size);
  FillBoard(projector ? candidate.projector : candidate.camera, &board);
  cv::Mat added;
  cv::bitwise_and(board, ~covered, added);
  *new_area = Fraction(added);
  cv::bitwise_or(covered, board, covered);
  *coverage = Fraction(covered);
}

cv::Vec3d BoardNormal(const cv::Mat& rvec) {
  cv::Matx33d rotation;
  cv::Rodrigues(rvec, rotation);
  return {rotation(0, 2), rotation(1, 2), rotation(2, 2)};
}

// The board normals of every pose in the camera frame (the candidate last),
// and the candidate's per-device RMS when there are poses enough to calibrate.
struct PoseGeometry {
  std::vector<cv::Vec3d> normals;
  double camera_rms_px = std::numeric_limits<double>::quiet_NaN();
  double projector_rms_px = std::numeric_limits<double>::quiet_NaN();
};

// With three poses or more, calibrateCamera over all of them gives both the
// candidate's error and every board's pose. With fewer, the poses come from
// solvePnP with a nominal camera (focal length the image width, centred
// principal point): tilts off by a few percent, enough to compare them.
PoseGeometry MeasureGeometry(const std::vector<PosePoints>& all, cv::Size camera_size, cv::Size projector_size) {
  PoseGeometry geometry;
  std::vector<std::vector<cv::Point3f>> board;
  std::vector<std::vector<cv::Point2f>> camera, projector;
  for (const PosePoints& pose : all) {
    board.push_back(pose.board);
    camera.push_back(pose.camera);
    projector.push_back(pose.projector);
  }
  const int flags = internal::DistortionFlags(/*fix_k3=*/true, /*fix_tangential=*/false);
  if (all.size() >= 3) {
    try {
      cv::Mat matrix = cv::Mat::eye(3, 3, CV_64F), distortion = cv::Mat::zeros(1, 5, CV_64F), per_view, unused;
      std::vector<cv::Mat> rvecs, tvecs;
      cv::calibrateCamera(board, camera, camera_size, matrix, distortion, rvecs, tvecs, unused, unused, per_view, flags);
      geometry.camera_rms_px = per_view.at<double>(per_view.rows * per_view.cols - 1);
      for (const cv::Mat& rvec : rvecs) geometry.normals.push_back(BoardNormal(rvec));
      matrix = cv::Mat::eye(3, 3, CV_64F);
      distortion = cv::Mat::zeros(1, 5, CV_64F);
      cv::calibrateCamera(board, projector, projector_size, matrix, distortion, rvecs, tvecs, unused, unused, per_view,
                          flags);
      geometry.projector_rms_px = per_view.at<double>(per_view.rows * per_view.cols - 1);
      return geometry;
    } catch (const cv::Exception&) {
      // Degenerate poses (e.g. all alike): fall back to the nominal camera.
      geometry = PoseGeometry{};
    }
  }
  const double focal = camera_size.width;
  const cv::Matx33d nominal(focal, 0, (camera_size.width - 1) / 2.0, 0, focal, (camera_size.height - 1) / 2.0, 0, 0, 1);
  for (const PosePoints& pose : all) {
    cv::Mat rvec, tvec;
    bool solved = false;
    try {
      solved = cv::solvePnP(pose.board, pose.camera, nominal, cv::noArray(), rvec, tvec);
    } catch (const cv::Exception&) {
      solved = false;
    }
    // An unknown normal (NaN) matches no tilt: the pose then counts as new.
    geometry.normals.push_back(solved ? BoardNormal(rvec) : cv::Vec3d(NAN, NAN, NAN));
  }
  return geometry;
}

double AngleDeg(const cv::Vec3d& a, const cv::Vec3d& b) {
  const double cosine = std::clamp(std::abs(a.dot(b)) / (cv::norm(a) * cv::norm(b)), 0.0, 1.0);
  return std::acos(cosine) * 180.0 / std::numbers::pi;
}

std::string Percent(double fraction) { return core::FormatNumber(std::round(fraction * 1000.0) / 10.0) + "%"; }

}  // namespace

core::StatusOr<PoseContribution> AssessPose(const std::vector<PoseObservation>& earlier,
                                            const PoseObservation& candidate, const BoardSpec& board,
                                            cv::Size camera_size, cv::Size projector_size,
                                            const PoseContributionOptions& options) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(board.Check());
  SLTUNE_RETURN_IF_ERROR(internal::CheckDeviceSize("camera", camera_size));
  SLTUNE_RETURN_IF_ERROR(internal::CheckDeviceSize("projector", projector_size));
  if (earlier.size() >= static_cast<std::size_t>(kPosesRange.hi))
    return core::InvalidArgument("earlier: at most " + std::to_string(kPosesRange.hi - 1) + " poses, got " +
                                 std::to_string(earlier.size()));
  const std::vector<cv::Point3f> board_points = board.ObjectPoints();
  std::vector<PosePoints> earlier_points;
  for (std::size_t i = 0; i < earlier.size(); ++i) {
    SLTUNE_RETURN_IF_ERROR(internal::CheckPoseShape("earlier[" + std::to_string(i) + "]", earlier[i], board));
    PosePoints pose = internal::FinitePairs(earlier[i], board_points);
    // Poses Calibrate would drop for too few corners count for nothing here either.
    if (pose.size() >= internal::MinPoseCorners(board)) earlier_points.push_back(std::move(pose));
  }
  SLTUNE_RETURN_IF_ERROR(internal::CheckPoseShape("candidate", candidate, board));
  const PosePoints candidate_points = internal::FinitePairs(candidate, board_points);
  if (candidate_points.size() < internal::MinPoseCorners(board)) {
    return core::InvalidArgument("candidate: only " + std::to_string(candidate_points.size()) + " of " +
                                 std::to_string(board.corner_count()) + " corners seen by both devices (at least " +
                                 std::to_string(internal::MinPoseCorners(board)) + " needed)");
  }

  PoseContribution result;
  result.corners = candidate_points.size();
  MeasureCoverage(earlier_points, candidate_points, camera_size, /*projector=*/false, &result.camera_coverage,
                  &result.camera_new_area);
  MeasureCoverage(earlier_points, candidate_points, projector_size, /*projector=*/true, &result.projector_coverage,
                  &result.projector_new_area);
  std::vector<PosePoints> all = earlier_points;
  all.push_back(candidate_points);
  const PoseGeometry geometry = MeasureGeometry(all, camera_size, projector_size);
  result.camera_rms_px = geometry.camera_rms_px;
  result.projector_rms_px = geometry.projector_rms_px;
  for (std::size_t i = 0; i + 1 < geometry.normals.size(); ++i) {
    const double angle = AngleDeg(geometry.normals[i], geometry.normals.back());
    if (std::isnan(result.nearest_tilt_deg) || angle < result.nearest_tilt_deg) result.nearest_tilt_deg = angle;
  }

  if (earlier_points.empty()) {
    result.why = "the first pose";
    return result;
  }
  const bool same_tilt = result.nearest_tilt_deg <= options.same_tilt_deg;
  const bool new_area = result.camera_new_area >= options.min_new_area || result.projector_new_area >= options.min_new_area;
  result.adds_nothing = same_tilt && !new_area;
  const std::string areas = "adds " + Percent(result.camera_new_area) + " of the camera image and " +
                            Percent(result.projector_new_area) + " of the projector's";
  const std::string tilt = "tilt " + core::FormatNumber(std::round(result.nearest_tilt_deg * 10.0) / 10.0) +
                           " degrees from the nearest pose's";
  if (result.adds_nothing) {
    result.why = "adds nothing: " + tilt + " (<= " + core::FormatNumber(options.same_tilt_deg) + ") and " + areas +
                 " (< " + Percent(options.min_new_area) + " each)";
  } else {
    result.why = std::string(same_tilt ? "new area: " : "new tilt: ") + tilt + ", " + areas;
  }
  return result;
}

}  // namespace sltune::scan
