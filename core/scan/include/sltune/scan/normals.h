// Point normals from a depth map's neighbourhood, for the PLY and other
// tools (SCANNING.md, "Outputs others read"): each point's normal is the
// cross product of its neighbours' differences along the image's x and y,
// taken only across neighbours on the same surface, unit length and facing
// the camera.
#pragma once

#include <vector>

#include <opencv2/core/types.hpp>

#include "sltune/core/status.h"
#include "sltune/scan/triangulation.h"

namespace sltune::scan {

struct NormalOptions {
  // A neighbour counts when its depth differs from the point's by at most
  // this fraction of the point's depth, (0, 1]: farther, it is another
  // surface (an occlusion edge) and would tilt the normal.
  double max_depth_step = 0.02;
  core::Status Check() const;
};

// One normal per map.points[i], in that order: unit, camera frame, pointing
// to the camera (n . p < 0). (0, 0, 0) where the neighbours do not tell: no
// usable neighbour along x or along y. A difference is central where both
// neighbours count, else one-sided. Errors: INVALID_ARGUMENT for a map that
// is not consistent (as the encoders check it) or bad options.
core::StatusOr<std::vector<cv::Point3f>> EstimateNormals(const DepthMap& map, const NormalOptions& options = {});

}  // namespace sltune::scan
