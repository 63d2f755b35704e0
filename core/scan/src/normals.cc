#include "sltune/scan/normals.h"

#include <cmath>
#include <limits>
#include <string>

#include "depth_map_check.h"
#include "sltune/core/format_number.h"

namespace sltune::scan {

core::Status NormalOptions::Check() const {
  if (!(max_depth_step > 0 && max_depth_step <= 1))
    return core::InvalidArgument("max_depth_step must be in (0, 1], got " + core::FormatNumber(max_depth_step));
  return core::Status::Ok();
}

namespace {

// The difference along one image axis at point `i` (pixel `at`), from the
// neighbours `before` and `after` (-1: none); false when neither counts.
bool AxisDifference(const DepthMap& map, const std::vector<int>& point_at, int i, int before, int after,
                    double max_step, cv::Point3d* difference) {
  const cv::Point3f& p = map.points[static_cast<std::size_t>(i)];
  auto usable = [&](int pixel) -> int {
    if (pixel < 0) return -1;
    const int j = point_at[static_cast<std::size_t>(pixel)];
    if (j < 0) return -1;
    return std::abs(map.points[static_cast<std::size_t>(j)].z - p.z) <= max_step * std::abs(p.z) ? j : -1;
  };
  const int a = usable(before), b = usable(after);
  if (a < 0 && b < 0) return false;
  const cv::Point3f& from = a >= 0 ? map.points[static_cast<std::size_t>(a)] : p;
  const cv::Point3f& to = b >= 0 ? map.points[static_cast<std::size_t>(b)] : p;
  *difference = cv::Point3d(to.x - from.x, to.y - from.y, to.z - from.z);
  return true;
}

}  // namespace

core::StatusOr<std::vector<cv::Point3f>> EstimateNormals(const DepthMap& map, const NormalOptions& options) {
  SLTUNE_RETURN_IF_ERROR(internal::CheckDepthMap(map));
  SLTUNE_RETURN_IF_ERROR(options.Check());
  const int w = map.width, h = map.height;
  std::vector<int> point_at(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), -1);
  for (std::size_t i = 0; i < map.pixel_index.size(); ++i)
    point_at[static_cast<std::size_t>(map.pixel_index[i])] = static_cast<int>(i);
  std::vector<cv::Point3f> normals(map.points.size(), cv::Point3f(0, 0, 0));
  for (std::size_t i = 0; i < map.points.size(); ++i) {
    const int pixel = map.pixel_index[i], x = pixel % w, y = pixel / w;
    cv::Point3d along_x, along_y;
    if (!AxisDifference(map, point_at, static_cast<int>(i), x > 0 ? pixel - 1 : -1, x + 1 < w ? pixel + 1 : -1,
                        options.max_depth_step, &along_x) ||
        !AxisDifference(map, point_at, static_cast<int>(i), y > 0 ? pixel - w : -1, y + 1 < h ? pixel + w : -1,
                        options.max_depth_step, &along_y))
      continue;
    cv::Point3d n = along_x.cross(along_y);
    const double length = std::sqrt(n.dot(n));
    if (!(length > std::numeric_limits<double>::min())) continue;  // parallel differences: no plane
    n *= 1.0 / length;
    const cv::Point3f& p = map.points[i];
    if (n.x * p.x + n.y * p.y + n.z * p.z > 0) n = -n;  // face the camera at the origin
    normals[i] = cv::Point3f(static_cast<float>(n.x), static_cast<float>(n.y), static_cast<float>(n.z));
  }
  return normals;
}

}  // namespace sltune::scan
