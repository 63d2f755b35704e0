#include "sltune/core/column_consistency.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "sltune/core/range_check.h"

namespace sltune::core {
namespace {

// The median of `values` (not empty; reordered): the mean of the two middle
// values for an even count.
double Median(std::vector<float>& values) {
  const std::size_t n = values.size();
  const auto upper = values.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(values.begin(), upper, values.end());
  if (n % 2 == 1) return *upper;
  const float lower = *std::max_element(values.begin(), upper);
  return 0.5 * (static_cast<double>(lower) + *upper);
}

}  // namespace

Status ConsistencyOptions::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckInRange("consistency.window", window, kConsistencyWindowRange));
  if (window % 2 == 0) return InvalidArgument("consistency.window must be odd, got " + std::to_string(window));
  return CheckInRange("consistency.max_jump", max_jump, kConsistencyJumpRange);
}

double ConsistencyOptions::JumpFor(double columns_per_pixel) const {
  if (max_jump > 0) return max_jump;
  const double step = std::isfinite(columns_per_pixel) && columns_per_pixel > 0 ? columns_per_pixel : 1.0;
  return kDefaultConsistencySteps * std::max(step, 1.0);
}

StatusOr<long long> RefuseInconsistentColumns(std::span<float> column, int width, int height, int window,
                                              double max_jump) {
  if (width < 1 || height < 1 || column.size() != static_cast<std::size_t>(width) * height)
    return InvalidArgument("column must hold width x height values, got " + std::to_string(column.size()) +
                           " for " + std::to_string(width) + " x " + std::to_string(height));
  SLTUNE_RETURN_IF_ERROR(CheckInRange("consistency.window", window, kConsistencyWindowRange));
  if (window % 2 == 0) return InvalidArgument("consistency.window must be odd, got " + std::to_string(window));
  if (!(max_jump > 0 && max_jump <= kConsistencyJumpRange.hi))
    return InvalidArgument("consistency.max_jump must be in (0, " + FormatNumber(kConsistencyJumpRange.hi) +
                           "], got " + FormatNumber(max_jump));
  const std::vector<float> input(column.begin(), column.end());  // the medians are of the input
  const int half = window / 2;
  std::vector<float> decided;
  decided.reserve(static_cast<std::size_t>(window) * window);
  long long refused = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * width + x;
      const float c = input[p];
      if (!std::isfinite(c)) continue;
      // Clipped symmetrically at the image's edges, so that the window stays
      // centred: a one-sided window's median is off the centre on a ramp.
      const int hx = std::min({half, x, width - 1 - x}), hy = std::min({half, y, height - 1 - y});
      if (hx == 0 && hy == 0) continue;  // a corner pixel: no window to judge it by
      // The window's decided columns, the pixel's own included: on a plane
      // their median is then the pixel's column exactly (a symmetric set).
      decided.clear();
      for (int v = y - hy; v <= y + hy; ++v)
        for (int u = x - hx; u <= x + hx; ++u) {
          const float n = input[static_cast<std::size_t>(v) * width + u];
          if (std::isfinite(n)) decided.push_back(n);
        }
      bool keep = false;
      if (decided.size() > 1) {  // else a lone match
        keep = std::abs(static_cast<double>(c) - Median(decided)) <= max_jump;
      }
      if (keep) continue;
      column[p] = std::numeric_limits<float>::quiet_NaN();
      ++refused;
    }
  }
  return refused;
}

}  // namespace sltune::core
