#include "sltune/scan/depth_score.h"

#include <algorithm>
#include <cmath>

namespace sltune::scan {

DepthScore ScoreDepth(const std::vector<float>& depth, const std::vector<float>& truth) {
  DepthScore score;
  if (depth.size() != truth.size()) return score;
  std::vector<double> errors_mm;
  long long within_1mm = 0, within_relative = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const double t = truth[i];
    if (!std::isfinite(t)) {
      score.points_off_truth += std::isfinite(depth[i]);
      continue;
    }
    ++score.valid_pixels;
    const double z = depth[i];
    if (!std::isfinite(z)) continue;
    const double error = std::abs(z - t);
    errors_mm.push_back(1000.0 * error);
    within_1mm += error <= 1e-3;
    within_relative += error <= 0.005 * t;
    score.beyond_10mm += error > 10e-3;
  }
  score.scanned = static_cast<long long>(errors_mm.size());
  if (errors_mm.empty()) return score;
  const auto middle = errors_mm.begin() + static_cast<std::ptrdiff_t>(errors_mm.size() / 2);
  std::nth_element(errors_mm.begin(), middle, errors_mm.end());
  score.median_abs_error_mm = *middle;
  score.within_1mm = static_cast<double>(within_1mm) / static_cast<double>(score.scanned);
  score.within_half_percent = static_cast<double>(within_relative) / static_cast<double>(score.scanned);
  return score;
}

}  // namespace sltune::scan
