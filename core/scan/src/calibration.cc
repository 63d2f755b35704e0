// Calibrate: calibrateCamera per device, stereoCalibrate, and the outlier
// loop that drops the worst pose until every pose fits; and the checks of a
// calibration (DeviceIntrinsics::Check, Calibration::Check).
#include "sltune/scan/calibration.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "pose_points.h"
#include "sltune/core/range_check.h"

namespace sltune::scan {

// ---- checks ----------------------------------------------------------------

core::Status DeviceIntrinsics::Check(std::string_view name) const {
  const std::string n(name);
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".width", width, kDeviceSideRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".height", height, kDeviceSideRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".fx", fx(), kFocalRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".fy", fy(), kFocalRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".cx", cx(), kPrincipalPointRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".cy", cy(), kPrincipalPointRange));
  // The rest is fixed by the model; anything else is a matrix OpenCV's
  // distortion model and our triangulation do not describe (skew, a
  // projective last row, a singular matrix).
  if (matrix(0, 1) != 0.0 || matrix(1, 0) != 0.0 || matrix(2, 0) != 0.0 || matrix(2, 1) != 0.0 ||
      matrix(2, 2) != 1.0) {
    return core::InvalidArgument(n + ".matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)");
  }
  static const char* const kCoefficientNames[5] = {"k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < 5; ++i) {
    SLTUNE_RETURN_IF_ERROR(core::CheckInRange(n + ".distortion." + kCoefficientNames[i], distortion[i], kDistortionRange));
  }
  return core::CheckInRange(n + ".rms_px", rms_px, kRmsRange);
}

double Calibration::baseline_m() const { return cv::norm(T); }

core::Status Calibration::Check() const {
  SLTUNE_RETURN_IF_ERROR(board.Check());
  SLTUNE_RETURN_IF_ERROR(camera.Check("camera"));
  SLTUNE_RETURN_IF_ERROR(projector.Check("projector"));
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(R.val[i])) return core::InvalidArgument("R must be finite");
  }
  const cv::Matx33d gram = R.t() * R - cv::Matx33d::eye();
  double worst = std::abs(cv::determinant(R) - 1.0);
  for (int i = 0; i < 9; ++i) worst = std::max(worst, std::abs(gram.val[i]));
  if (!(worst <= kRotationTolerance)) {
    return core::InvalidArgument("R must be a rotation (R^T R = I, det R = 1, to " + core::FormatNumber(kRotationTolerance) +
                                 "), off by " + core::FormatNumber(worst));
  }
  static const char* const kAxes[3] = {"T.x", "T.y", "T.z"};
  for (int i = 0; i < 3; ++i) SLTUNE_RETURN_IF_ERROR(core::CheckInRange(kAxes[i], T[i], kTranslationRange));
  if (!(baseline_m() > 0.0)) return core::InvalidArgument("T must not be zero (the baseline |T| is 0)");
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("stereo_rms_px", stereo_rms_px, kRmsRange));
  int used = 0;
  long long corners = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const PoseReport& pose = poses[i];
    const std::string name = "poses[" + std::to_string(i) + "]";
    SLTUNE_RETURN_IF_ERROR(core::CheckInRange(name + ".corners", pose.corners, core::IntRange{0, board.corner_count()}));
    for (const auto& [field, value] : {std::pair{".camera_rms_px", pose.camera_rms_px},
                                       std::pair{".projector_rms_px", pose.projector_rms_px}}) {
      if (std::isnan(value) && !pose.used) continue;  // never fitted
      SLTUNE_RETURN_IF_ERROR(core::CheckInRange(name + field, value, kRmsRange));
    }
    if (pose.used != pose.dropped_because.empty())
      return core::InvalidArgument(name + ".dropped_because must be given exactly when the pose is not used");
    if (pose.used) {
      ++used;
      corners += pose.corners;
    }
  }
  if (poses_used != used)
    return core::InvalidArgument("poses_used must count the used poses (" + std::to_string(used) + "), got " +
                                 std::to_string(poses_used));
  if (corners_used != corners)
    return core::InvalidArgument("corners_used must count the used poses' corners (" + std::to_string(corners) +
                                 "), got " + std::to_string(corners_used));
  return core::Status::Ok();
}

core::Status CalibrationOptions::Check() const {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("min_poses", min_poses, kPosesRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("max_poses", max_poses, core::IntRange{min_poses, kPosesRange.hi}));
  return core::CheckInRange("max_pose_rms_px", max_pose_rms_px, kMaxPoseRmsRange);
}

// ---- the fit ---------------------------------------------------------------

namespace {

using internal::PosePoints;

// calibrateCamera to the last bit it can: its default (30 iterations) stops
// before the noise floor on exact synthetic corners.
const cv::TermCriteria kFitCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, DBL_EPSILON);

struct DeviceFit {
  cv::Mat matrix, distortion;
  std::vector<double> per_view_rms;
};

struct StereoFit {
  cv::Mat camera_matrix, camera_distortion, projector_matrix, projector_distortion;
  cv::Mat R, T;
  double rms = 0.0;
  std::vector<double> camera_rms, projector_rms;  // per used pose
};

// The point lists of the active poses, for one device or both.
struct ActiveLists {
  std::vector<std::vector<cv::Point3f>> board;
  std::vector<std::vector<cv::Point2f>> camera, projector;
};

ActiveLists ListsOf(const std::vector<PosePoints>& points, const std::vector<int>& active) {
  ActiveLists lists;
  for (int index : active) {
    lists.board.push_back(points[index].board);
    lists.camera.push_back(points[index].camera);
    lists.projector.push_back(points[index].projector);
  }
  return lists;
}

core::StatusOr<DeviceFit> FitDevice(const std::vector<std::vector<cv::Point3f>>& board,
                                    const std::vector<std::vector<cv::Point2f>>& image, cv::Size size, int flags,
                                    const char* name) {
  DeviceFit fit;
  fit.matrix = cv::Mat::eye(3, 3, CV_64F);
  fit.distortion = cv::Mat::zeros(1, 5, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat per_view, std_intrinsics, std_extrinsics;
  try {
    cv::calibrateCamera(board, image, size, fit.matrix, fit.distortion, rvecs, tvecs, std_intrinsics, std_extrinsics,
                        per_view, flags, kFitCriteria);
  } catch (const cv::Exception& e) {
    return core::FailedPrecondition(std::string("calibrateCamera (") + name + ") failed: " + e.what());
  }
  per_view.reshape(1, 1).copyTo(fit.per_view_rms);
  if (!cv::checkRange(fit.matrix) || !cv::checkRange(fit.distortion) || fit.per_view_rms.size() != board.size())
    return core::FailedPrecondition(std::string("calibrateCamera (") + name + ") did not converge");
  return fit;
}

core::StatusOr<StereoFit> FitStereo(const ActiveLists& lists, const DeviceFit& camera, const DeviceFit& projector,
                                    cv::Size camera_size, const CalibrationOptions& options) {
  StereoFit fit;
  fit.camera_matrix = camera.matrix.clone();
  fit.camera_distortion = camera.distortion.clone();
  fit.projector_matrix = projector.matrix.clone();
  fit.projector_distortion = projector.distortion.clone();
  const int flags = (options.refine_intrinsics_in_stereo ? cv::CALIB_USE_INTRINSIC_GUESS : cv::CALIB_FIX_INTRINSIC) |
                    internal::DistortionFlags(options.fix_k3, options.fix_tangential);
  cv::Mat essential, fundamental, per_view;
  try {
    fit.rms = cv::stereoCalibrate(lists.board, lists.camera, lists.projector, fit.camera_matrix, fit.camera_distortion,
                                  fit.projector_matrix, fit.projector_distortion, camera_size, fit.R, fit.T, essential,
                                  fundamental, per_view, flags, kFitCriteria);
  } catch (const cv::Exception& e) {
    return core::FailedPrecondition(std::string("stereoCalibrate failed: ") + e.what());
  }
  if (!std::isfinite(fit.rms) || !cv::checkRange(fit.R) || !cv::checkRange(fit.T) ||
      !cv::checkRange(fit.camera_matrix) || !cv::checkRange(fit.projector_matrix) ||
      per_view.rows != static_cast<int>(lists.board.size()) || per_view.cols != 2)
    return core::FailedPrecondition("stereoCalibrate did not converge");
  per_view.convertTo(per_view, CV_64F);
  for (int v = 0; v < per_view.rows; ++v) {
    fit.camera_rms.push_back(per_view.at<double>(v, 0));
    fit.projector_rms.push_back(per_view.at<double>(v, 1));
  }
  return fit;
}

DeviceIntrinsics IntrinsicsOf(const cv::Mat& matrix, const cv::Mat& distortion, cv::Size size) {
  DeviceIntrinsics device;
  device.width = size.width;
  device.height = size.height;
  device.matrix = cv::Matx33d(matrix);
  // calibrateCamera leaves the fixed entries at exactly 0 and 1; make sure.
  device.matrix(0, 1) = device.matrix(1, 0) = device.matrix(2, 0) = device.matrix(2, 1) = 0.0;
  device.matrix(2, 2) = 1.0;
  const cv::Mat coefficients = distortion.reshape(1, 1);
  for (int i = 0; i < 5; ++i) device.distortion[i] = i < coefficients.cols ? coefficients.at<double>(0, i) : 0.0;
  return device;
}

// RMS over poses of per-pose RMS values weighted by their corner counts.
double PooledRms(const std::vector<double>& per_pose, const std::vector<int>& corners) {
  double sum = 0.0;
  long long count = 0;
  for (std::size_t i = 0; i < per_pose.size(); ++i) {
    sum += per_pose[i] * per_pose[i] * corners[i];
    count += corners[i];
  }
  return count > 0 ? std::sqrt(sum / static_cast<double>(count)) : 0.0;
}

std::string DroppedSummary(const std::vector<PoseReport>& reports) {
  std::string summary;
  for (std::size_t i = 0; i < reports.size(); ++i) {
    if (reports[i].used || reports[i].dropped_because.empty()) continue;
    summary += (summary.empty() ? "" : "; ") + ("pose " + std::to_string(i) + ": " + reports[i].dropped_because);
  }
  return summary.empty() ? "none dropped" : summary;
}

}  // namespace

core::StatusOr<Calibration> Calibrate(const std::vector<PoseObservation>& poses, const BoardSpec& board,
                                      cv::Size camera_size, cv::Size projector_size,
                                      const CalibrationOptions& options) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(board.Check());
  SLTUNE_RETURN_IF_ERROR(internal::CheckDeviceSize("camera", camera_size));
  SLTUNE_RETURN_IF_ERROR(internal::CheckDeviceSize("projector", projector_size));
  if (static_cast<long long>(poses.size()) > options.max_poses)
    return core::InvalidArgument("poses: at most max_poses = " + std::to_string(options.max_poses) + ", got " +
                                 std::to_string(poses.size()));
  const std::vector<cv::Point3f> board_points = board.ObjectPoints();
  std::vector<PosePoints> points;
  std::vector<PoseReport> reports(poses.size());
  std::vector<int> active;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    SLTUNE_RETURN_IF_ERROR(internal::CheckPoseShape("poses[" + std::to_string(i) + "]", poses[i], board));
    points.push_back(internal::FinitePairs(poses[i], board_points));
    reports[i].corners = points.back().size();
    if (points.back().size() < internal::MinPoseCorners(board)) {
      reports[i].dropped_because = "only " + std::to_string(reports[i].corners) + " of " +
                                   std::to_string(board.corner_count()) + " corners seen by both devices (at least " +
                                   std::to_string(internal::MinPoseCorners(board)) + " needed)";
    } else {
      active.push_back(static_cast<int>(i));
    }
  }

  const int device_flags = internal::DistortionFlags(options.fix_k3, options.fix_tangential);
  // Drop the worst pose while any exceeds max_pose_rms_px: one outlier
  // inflates every pose's error, so only the worst is known to be bad.
  for (;;) {
    if (static_cast<int>(active.size()) < options.min_poses) {
      return core::FailedPrecondition("only " + std::to_string(active.size()) + " of " + std::to_string(poses.size()) +
                                      " poses are usable, min_poses = " + std::to_string(options.min_poses) +
                                      " (dropped: " + DroppedSummary(reports) + ")");
    }
    const ActiveLists lists = ListsOf(points, active);
    auto camera = FitDevice(lists.board, lists.camera, camera_size, device_flags, "camera");
    if (!camera.ok()) return camera.status();
    auto projector = FitDevice(lists.board, lists.projector, projector_size, device_flags, "projector");
    if (!projector.ok()) return projector.status();
    auto stereo = FitStereo(lists, *camera, *projector, camera_size, options);
    if (!stereo.ok()) return stereo.status();

    std::size_t worst = 0;
    double worst_rms = -1.0;
    std::string worst_why;
    for (std::size_t a = 0; a < active.size(); ++a) {
      const std::pair<double, const char*> candidates[4] = {
          {camera->per_view_rms[a], "camera rms "},
          {projector->per_view_rms[a], "projector rms "},
          {stereo->camera_rms[a], "stereo fit's camera rms "},
          {stereo->projector_rms[a], "stereo fit's projector rms "}};
      for (const auto& [rms, what] : candidates) {
        if (rms > worst_rms) {
          worst_rms = rms;
          worst = a;
          worst_why = what;
        }
      }
    }
    if (worst_rms > options.max_pose_rms_px) {
      PoseReport& report = reports[active[worst]];
      const bool in_stereo = worst_why.starts_with("stereo");
      report.camera_rms_px = in_stereo ? stereo->camera_rms[worst] : camera->per_view_rms[worst];
      report.projector_rms_px = in_stereo ? stereo->projector_rms[worst] : projector->per_view_rms[worst];
      report.dropped_because = worst_why + core::FormatNumber(worst_rms) + " px > max_pose_rms_px = " +
                               core::FormatNumber(options.max_pose_rms_px);
      if (in_stereo) report.dropped_because += " (the devices disagree on the board's pose: did it move?)";
      active.erase(active.begin() + static_cast<std::ptrdiff_t>(worst));
      continue;
    }

    Calibration calibration;
    calibration.board = board;
    calibration.camera = IntrinsicsOf(stereo->camera_matrix, stereo->camera_distortion, camera_size);
    calibration.projector = IntrinsicsOf(stereo->projector_matrix, stereo->projector_distortion, projector_size);
    calibration.R = cv::Matx33d(stereo->R);
    calibration.T = cv::Vec3d(stereo->T.reshape(1, 3));
    calibration.stereo_rms_px = stereo->rms;
    std::vector<int> corners;
    for (std::size_t a = 0; a < active.size(); ++a) {
      PoseReport& report = reports[active[a]];
      report.used = true;
      report.camera_rms_px = stereo->camera_rms[a];
      report.projector_rms_px = stereo->projector_rms[a];
      corners.push_back(report.corners);
      calibration.corners_used += report.corners;
    }
    calibration.camera.rms_px = PooledRms(stereo->camera_rms, corners);
    calibration.projector.rms_px = PooledRms(stereo->projector_rms, corners);
    calibration.poses = std::move(reports);
    calibration.poses_used = static_cast<int>(active.size());
    const core::Status valid = calibration.Check();
    if (!valid.ok()) return core::FailedPrecondition("the fit gave an unusable calibration: " + valid.message());
    return calibration;
  }
}

}  // namespace sltune::scan
