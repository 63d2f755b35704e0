// The point lists OpenCV's calibration functions take, built from poses, and
// the input checks Calibrate and AssessPose share (one home, for the unity
// build and for one wording of each message).
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/types.hpp>

#include "sltune/core/range_check.h"
#include "sltune/scan/calibration.h"

namespace sltune::scan::internal {

// One pose's corners that are finite in both devices, with their board points.
struct PosePoints {
  std::vector<cv::Point3f> board;
  std::vector<cv::Point2f> camera, projector;
  int size() const { return static_cast<int>(board.size()); }
};

// A pose needs half its board: fewer corners, bunched in one part of it, say
// little about its tilt and make the pose's fit fragile.
inline int MinPoseCorners(const BoardSpec& board) { return std::max(4, (board.corner_count() + 1) / 2); }

inline core::Status CheckDeviceSize(const std::string& name, cv::Size size) {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange(name + ".width", size.width, kDeviceSideRange));
  return core::CheckInRange(name + ".height", size.height, kDeviceSideRange);
}

inline core::Status CheckPoseShape(const std::string& name, const PoseObservation& pose, const BoardSpec& board) {
  const auto expected = static_cast<std::size_t>(board.corner_count());
  if (pose.camera.size() != expected || pose.projector.size() != expected) {
    return core::InvalidArgument(name + ".camera and " + name + ".projector must hold the board's " +
                                 std::to_string(expected) + " corners each, got " + std::to_string(pose.camera.size()) +
                                 " and " + std::to_string(pose.projector.size()));
  }
  return core::Status::Ok();
}

inline bool IsFinite(const cv::Point2f& p) { return std::isfinite(p.x) && std::isfinite(p.y); }

// The pairs of `pose` finite in both devices (pose already shape-checked).
inline PosePoints FinitePairs(const PoseObservation& pose, const std::vector<cv::Point3f>& board_points) {
  PosePoints points;
  for (std::size_t i = 0; i < board_points.size(); ++i) {
    if (!IsFinite(pose.camera[i]) || !IsFinite(pose.projector[i])) continue;
    points.board.push_back(board_points[i]);
    points.camera.push_back(pose.camera[i]);
    points.projector.push_back(pose.projector[i]);
  }
  return points;
}

// calibrateCamera's distortion flags of the options.
inline int DistortionFlags(bool fix_k3, bool fix_tangential) {
  return (fix_k3 ? cv::CALIB_FIX_K3 : 0) | (fix_tangential ? cv::CALIB_ZERO_TANGENT_DIST : 0);
}

}  // namespace sltune::scan::internal
