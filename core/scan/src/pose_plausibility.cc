// CheckPosesPlausible: poses from outside checked before any fit
// (pose_plausibility.h has the rules and why).
#include "sltune/scan/pose_plausibility.h"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "pose_points.h"
#include "sltune/core/format_number.h"

namespace sltune::scan {
namespace {

using internal::PosePoints;

double RmsSpread(const std::vector<cv::Point2f>& points) {
  cv::Point2d centre(0, 0);
  for (const cv::Point2f& p : points) centre += cv::Point2d(p.x, p.y);
  centre *= 1.0 / static_cast<double>(points.size());
  double sum = 0;
  for (const cv::Point2f& p : points)
    sum += (p.x - centre.x) * (p.x - centre.x) + (p.y - centre.y) * (p.y - centre.y);
  return std::sqrt(sum / static_cast<double>(points.size()));
}

// RMS distance (pixels) of `image` from the least-squares homography of
// `grid`; infinite when no homography fits (degenerate corners).
double BoardFitRms(const std::vector<cv::Point2f>& grid, const std::vector<cv::Point2f>& image) {
  const cv::Mat h = cv::findHomography(grid, image, 0);
  if (h.empty()) return std::numeric_limits<double>::infinity();
  std::vector<cv::Point2f> mapped;
  cv::perspectiveTransform(grid, mapped, h);
  double sum = 0;
  for (std::size_t i = 0; i < image.size(); ++i) {
    const double dx = mapped[i].x - image[i].x, dy = mapped[i].y - image[i].y;
    sum += dx * dx + dy * dy;
  }
  return std::sqrt(sum / static_cast<double>(image.size()));
}

std::string Px(double value) { return core::FormatNumber(std::round(value * 1000) / 1000) + " px"; }

core::Status CheckInside(const std::string& field, const std::vector<cv::Point2f>& corners,
                         cv::Size size) {
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const cv::Point2f& p = corners[i];
    if (!internal::IsFinite(p)) continue;
    if (p.x < -0.5f || p.y < -0.5f || p.x > size.width - 0.5f || p.y > size.height - 0.5f)
      return core::InvalidArgument(field + ": corner " + std::to_string(i) + " = (" +
                                   core::FormatNumber(p.x) + ", " + core::FormatNumber(p.y) +
                                   ") is outside the " + std::to_string(size.width) + " x " +
                                   std::to_string(size.height) + " image");
  }
  return core::Status::Ok();
}

core::Status CheckBoardView(const std::string& field, const std::vector<cv::Point2f>& grid,
                            const std::vector<cv::Point2f>& image) {
  const double spread = RmsSpread(image);
  if (!(spread >= kMinBoardSpreadPx))
    return core::InvalidArgument(field + ": the corners spread " + Px(spread) + " RMS, less than " +
                                 Px(kMinBoardSpreadPx) + ": no detector finds a board that small");
  const double rms = BoardFitRms(grid, image), bound = kMaxBoardFitResidual * spread;
  if (!(rms <= bound))
    return core::InvalidArgument(field + ": the corners are no view of the board: " + Px(rms) +
                                 " RMS from the board's best homography, more than " + Px(bound) +
                                 " (" + core::FormatNumber(kMaxBoardFitResidual) + " of their " +
                                 Px(spread) + " spread)");
  return core::Status::Ok();
}

// Sampson distance (pixels, the first-order distance of the pair to the
// epipolar constraint x_p^T F x_c = 0); 0 where the gradient vanishes (both
// points at their epipoles, where every F fits).
double SampsonPx(const cv::Matx33d& f, const cv::Point2f& camera, const cv::Point2f& projector) {
  const cv::Vec3d c(camera.x, camera.y, 1), p(projector.x, projector.y, 1);
  const cv::Vec3d fc = f * c, ftp = f.t() * p;
  const double e = p.dot(fc),
               gradient = fc[0] * fc[0] + fc[1] * fc[1] + ftp[0] * ftp[0] + ftp[1] * ftp[1];
  return gradient > 0 ? std::abs(e) / std::sqrt(gradient) : 0.0;
}

core::Status CheckOneRig(const std::vector<PosePoints>& poses, std::string_view name,
                         cv::Size camera_size, cv::Size projector_size) {
  if (poses.size() < 2) return core::Status::Ok();
  std::vector<cv::Point2f> camera, projector;
  for (const PosePoints& pose : poses) {
    camera.insert(camera.end(), pose.camera.begin(), pose.camera.end());
    projector.insert(projector.end(), pose.projector.begin(), pose.projector.end());
  }
  const double diagonal = std::max(std::hypot(camera_size.width, camera_size.height),
                                   std::hypot(projector_size.width, projector_size.height));
  const double bound = kMaxEpipolarResidual * diagonal;
  // RANSAC: a junk pose among good ones is outvoted instead of bending the
  // fit. Its inlier threshold is a quarter of the bound: a pose that is only
  // near the rig's geometry must not join the fit it is judged against.
  const cv::Mat fitted =
      cv::findFundamentalMat(camera, projector, cv::FM_RANSAC, bound / 4, 0.999, 2000);
  if (fitted.rows != 3 || fitted.cols != 3)
    return core::Status::Ok();  // degenerate (coplanar): cannot judge
  const cv::Matx33d f(fitted);
  int worst = -1;
  double worst_rms = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    double sum = 0;
    for (int j = 0; j < poses[i].size(); ++j) {
      const double d = SampsonPx(f, poses[i].camera[j], poses[i].projector[j]);
      sum += d * d;
    }
    const double rms = std::sqrt(sum / poses[i].size());
    if (!(rms <= worst_rms)) {
      worst = static_cast<int>(i);
      worst_rms = rms;
    }
  }
  if (worst < 0 || worst_rms <= bound) return core::Status::Ok();
  return core::InvalidArgument(
      std::string(name) + "[" + std::to_string(worst) +
      "]: its camera and projector corners are not in the rig's relative pose of the other "
      "poses: " +
      Px(worst_rms) + " RMS from their epipolar geometry, more than " + Px(bound) + " (" +
      core::FormatNumber(kMaxEpipolarResidual) + " of the " + Px(diagonal) + " image diagonal)");
}

}  // namespace

core::Status CheckPosesPlausible(const std::vector<PoseObservation>& poses, const BoardSpec& board,
                                 cv::Size camera_size, cv::Size projector_size,
                                 std::string_view name) {
  SLTUNE_RETURN_IF_ERROR(board.Check());
  SLTUNE_RETURN_IF_ERROR(internal::CheckDeviceSize("camera", camera_size));
  SLTUNE_RETURN_IF_ERROR(internal::CheckDeviceSize("projector", projector_size));
  const std::vector<cv::Point3f> board_points = board.ObjectPoints();
  std::vector<PosePoints> kept;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const std::string field = std::string(name) + "[" + std::to_string(i) + "]";
    SLTUNE_RETURN_IF_ERROR(internal::CheckPoseShape(field, poses[i], board));
    SLTUNE_RETURN_IF_ERROR(CheckInside(field + ".camera", poses[i].camera, camera_size));
    SLTUNE_RETURN_IF_ERROR(CheckInside(field + ".projector", poses[i].projector, projector_size));
    PosePoints points = internal::FinitePairs(poses[i], board_points);
    if (points.size() < internal::MinPoseCorners(board))
      return core::InvalidArgument(field + ": " + std::to_string(points.size()) +
                                   " corners finite in both devices, fewer than half the board's " +
                                   std::to_string(board.corner_count()));
    // The board plane in squares: a homography absorbs the scale anyway.
    std::vector<cv::Point2f> grid;
    for (const cv::Point3f& b : points.board)
      grid.emplace_back(b.x / static_cast<float>(board.square_m),
                        b.y / static_cast<float>(board.square_m));
    SLTUNE_RETURN_IF_ERROR(CheckBoardView(field + ".camera", grid, points.camera));
    SLTUNE_RETURN_IF_ERROR(CheckBoardView(field + ".projector", grid, points.projector));
    for (std::size_t earlier = 0; earlier < i; ++earlier) {
      double sum = 0;
      int shared = 0;
      for (std::size_t c = 0; c < poses[i].camera.size(); ++c) {
        const cv::Point2f a = poses[i].camera[c], b = poses[earlier].camera[c];
        if (!internal::IsFinite(a) || !internal::IsFinite(b)) continue;
        sum += (a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y);
        ++shared;
      }
      const double rms =
          shared > 0 ? std::sqrt(sum / shared) : std::numeric_limits<double>::infinity();
      if (rms < kDuplicatePosePx)
        return core::InvalidArgument(field + " repeats " + std::string(name) + "[" +
                                     std::to_string(earlier) + "]: its camera corners are " +
                                     Px(rms) + " RMS from that pose's, less than " +
                                     Px(kDuplicatePosePx) +
                                     " (the same view twice adds nothing and makes the fit "
                                     "degenerate)");
    }
    kept.push_back(std::move(points));
  }
  return CheckOneRig(kept, name, camera_size, projector_size);
}

}  // namespace sltune::scan
