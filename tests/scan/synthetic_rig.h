// A synthetic projector-camera rig for the scan tests: the project's virtual
// rig's numbers (docs/virtual-rig.md), boards placed in front of it, and what
// the devices see of them, all computed here in double precision without the
// library under test (projections by cv::projectPoints or by hand).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "sltune/scan/board.h"
#include "sltune/scan/calibration.h"

namespace sltune::scan::testing {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

inline cv::Matx33d RotationX(double deg) {
  const double a = deg * std::numbers::pi / 180.0;
  return {1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)};
}
inline cv::Matx33d RotationY(double deg) {
  const double a = deg * std::numbers::pi / 180.0;
  return {std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)};
}
inline cv::Matx33d RotationZ(double deg) {
  const double a = deg * std::numbers::pi / 180.0;
  return {std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1};
}

// Portable Gaussian draws (Box-Muller on mt19937_64, whose output the
// standard fixes; std::normal_distribution differs between libraries).
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : engine_(seed) {}
  double operator()(double sigma) {
    const double u1 = (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    return sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

 private:
  std::mt19937_64 engine_;
};

inline DeviceIntrinsics Pinhole(int width, int height, double focal) {
  DeviceIntrinsics device;
  device.width = width;
  device.height = height;
  device.matrix = cv::Matx33d(focal, 0, (width - 1) / 2.0, 0, focal, (height - 1) / 2.0, 0, 0, 1);
  return device;
}

// The virtual rig: camera 640 x 480, f = 600, centred; projector 1024 x 768,
// f = 850, centred, at X = +0.12 m, turned -5.71 degrees about y (its
// projector-to-camera rotation R_pc, so X_c = R_pc X_p + C). In OpenCV's
// convention X_p = R X_c + T: R = R_pc^T, T = -R_pc^T C.
inline Calibration VirtualRigCalibration() {
  Calibration calibration;
  calibration.camera = Pinhole(640, 480, 600.0);
  calibration.projector = Pinhole(1024, 768, 850.0);
  const cv::Matx33d projector_to_camera = RotationY(-5.71);
  const cv::Vec3d projector_centre(0.12, 0.0, 0.0);
  calibration.R = projector_to_camera.t();
  calibration.T = -(projector_to_camera.t() * projector_centre);
  return calibration;
}

// A board pose: board point b (board frame, metres, z = 0 on the board) is
// at rotation * b + translation in the camera frame.
struct BoardPose {
  cv::Matx33d rotation;
  cv::Vec3d translation;
  cv::Vec3d normal() const { return {rotation(0, 2), rotation(1, 2), rotation(2, 2)}; }
};

// A pose tilted by (about_x, about_y, about_z) degrees whose inner corners'
// centre is at `centre` (camera frame).
inline BoardPose PoseAt(const BoardSpec& board, double about_x, double about_y, double about_z, cv::Vec3d centre) {
  BoardPose pose;
  pose.rotation = RotationZ(about_z) * RotationY(about_y) * RotationX(about_x);
  const cv::Vec3d board_centre(0.5 * (board.inner_columns - 1) * board.square_m,
                               0.5 * (board.inner_rows - 1) * board.square_m, 0.0);
  pose.translation = centre - pose.rotation * board_centre;
  return pose;
}

// Ten poses at 0.6-1.0 m, tilted 20-40 degrees about both axes, spread over
// both images (every corner inside both; calibration_test checks it).
inline std::vector<BoardPose> TenBoardPoses(const BoardSpec& board) {
  return {
      PoseAt(board, 25, 0, 0, {0.0, 0.0, 0.6}),       PoseAt(board, -25, 15, 5, {0.05, -0.05, 0.7}),
      PoseAt(board, 0, 30, -5, {-0.05, 0.03, 0.8}),   PoseAt(board, 15, -35, 10, {0.06, 0.06, 0.9}),
      PoseAt(board, -30, -20, 0, {-0.08, -0.07, 1.0}), PoseAt(board, 35, 20, -10, {0.1, 0.09, 0.75}),
      PoseAt(board, -15, 40, 15, {-0.1, 0.0, 0.85}),  PoseAt(board, 25, -25, -15, {0.0, -0.1, 0.95}),
      PoseAt(board, -40, 5, 0, {0.1, 0.08, 0.65}),    PoseAt(board, 5, -40, 5, {-0.1, -0.07, 0.9}),
  };
}

// The board's inner corners in the camera frame.
inline std::vector<cv::Point3d> CornersInCamera(const BoardSpec& board, const BoardPose& pose) {
  std::vector<cv::Point3d> corners;
  for (const cv::Point3f& b : board.ObjectPoints()) {
    const cv::Vec3d x = pose.rotation * cv::Vec3d(b.x, b.y, b.z) + pose.translation;
    corners.emplace_back(x[0], x[1], x[2]);
  }
  return corners;
}

// cv::projectPoints of camera-frame points into a device whose frame is
// (rotation, translation) from the camera's.
inline std::vector<cv::Point2f> ProjectInto(const DeviceIntrinsics& device, const cv::Matx33d& rotation,
                                            const cv::Vec3d& translation, const std::vector<cv::Point3d>& points) {
  cv::Vec3d rvec;
  cv::Rodrigues(rotation, rvec);
  std::vector<cv::Point2d> projected;
  cv::projectPoints(points, rvec, translation, cv::Mat(device.matrix),
                    cv::Mat(1, 5, CV_64F, const_cast<double*>(device.distortion.data())), projected);
  return {projected.begin(), projected.end()};
}
inline std::vector<cv::Point2f> ProjectIntoCamera(const Calibration& rig, const std::vector<cv::Point3d>& points) {
  return ProjectInto(rig.camera, cv::Matx33d::eye(), cv::Vec3d(0, 0, 0), points);
}
inline std::vector<cv::Point2f> ProjectIntoProjector(const Calibration& rig, const std::vector<cv::Point3d>& points) {
  return ProjectInto(rig.projector, rig.R, rig.T, points);
}

// The undistorted ray (z = 1) of camera pixel (x, y) for a camera without distortion.
inline cv::Vec3d PinholeRay(const DeviceIntrinsics& camera, double x, double y) {
  return {(x - camera.cx()) / camera.fx(), (y - camera.cy()) / camera.fy(), 1.0};
}

// Where camera ray `ray` meets the board's plane, in board coordinates (z ~ 0),
// and the camera-frame point; false when it meets it behind the camera.
inline bool HitBoard(const BoardPose& pose, const cv::Vec3d& ray, cv::Vec3d* board_point, cv::Vec3d* camera_point) {
  const cv::Vec3d n = pose.normal();
  const double t = n.dot(pose.translation) / n.dot(ray);
  if (!(t > 0.0)) return false;
  *camera_point = t * ray;
  *board_point = pose.rotation.t() * (*camera_point - pose.translation);
  return true;
}

// The projector pixel (u, v) of a camera-frame point, pinhole projector
// (no distortion), by hand.
inline cv::Point2d PinholeProjector(const Calibration& rig, const cv::Vec3d& camera_point) {
  const cv::Vec3d p = rig.R * camera_point + rig.T;
  return {rig.projector.fx() * p[0] / p[2] + rig.projector.cx(), rig.projector.fy() * p[1] / p[2] + rig.projector.cy()};
}

struct Maps {
  cv::Mat columns, rows;
};

// The decoded maps of a board pose: the board (white border included, one
// square beyond the checker) lit by the projector; elsewhere NaN.
inline Maps DecodedBoardMaps(const Calibration& rig, const BoardSpec& board, const testing::BoardPose& pose, double noise_sigma,
                 testing::Gaussian& noise) {
  Maps maps{cv::Mat(rig.camera.height, rig.camera.width, CV_32F, cv::Scalar(NAN)),
            cv::Mat(rig.camera.height, rig.camera.width, CV_32F, cv::Scalar(NAN))};
  const double s = board.square_m;
  for (int y = 0; y < rig.camera.height; ++y) {
    for (int x = 0; x < rig.camera.width; ++x) {
      cv::Vec3d on_board, point;
      if (!testing::HitBoard(pose, testing::PinholeRay(rig.camera, x, y), &on_board, &point)) continue;
      if (on_board[0] < -2 * s || on_board[0] > (board.inner_columns + 1) * s || on_board[1] < -2 * s ||
          on_board[1] > (board.inner_rows + 1) * s)
        continue;
      const cv::Point2d uv = testing::PinholeProjector(rig, point);
      if (uv.x < 0 || uv.x > rig.projector.width - 1 || uv.y < -0.5 || uv.y > rig.projector.height - 0.5) continue;
      maps.columns.at<float>(y, x) = static_cast<float>(uv.x + noise(noise_sigma));
      maps.rows.at<float>(y, x) = static_cast<float>(uv.y + noise(noise_sigma));
    }
  }
  return maps;
}

}  // namespace sltune::scan::testing
