// The consistency every encoder of a DepthMap needs (scan_outputs.h).
#pragma once

#include <cmath>
#include <string>

#include "sltune/core/range_check.h"
#include "sltune/scan/triangulation.h"

namespace sltune::scan::internal {

inline core::Status CheckDepthMap(const DepthMap& map) {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("depth map width", map.width, kDeviceSideRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("depth map height", map.height, kDeviceSideRange));
  const std::size_t pixels = static_cast<std::size_t>(map.width) * static_cast<std::size_t>(map.height);
  if (map.depth_m.size() != pixels)
    return core::InvalidArgument("depth map: depth_m must hold width x height = " + std::to_string(pixels) +
                                 " values, got " + std::to_string(map.depth_m.size()));
  if (map.points.size() != map.pixel_index.size())
    return core::InvalidArgument("depth map: points (" + std::to_string(map.points.size()) + ") and pixel_index (" +
                                 std::to_string(map.pixel_index.size()) + ") must have the same length");
  for (std::size_t i = 0; i < map.pixel_index.size(); ++i) {
    if (map.pixel_index[i] < 0 || static_cast<std::size_t>(map.pixel_index[i]) >= pixels)
      return core::InvalidArgument("depth map: pixel_index[" + std::to_string(i) + "] must be in [0, " +
                                   std::to_string(pixels - 1) + "], got " + std::to_string(map.pixel_index[i]));
    const cv::Point3f& p = map.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return core::InvalidArgument("depth map: points[" + std::to_string(i) + "] must be finite");
  }
  return core::Status::Ok();
}

}  // namespace sltune::scan::internal
