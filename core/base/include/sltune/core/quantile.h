// The value at a fraction of a set of values (a median, a percentile), found
// by partial sorting: the one rule for medians and percentiles of frames,
// errors and clouds, in core and in the pictures the clients draw.
#pragma once

#include <algorithm>
#include <cstddef>
#include <span>

namespace sltune::core {

// The element of rank round(q (n - 1)) of `values` (q clamped to [0, 1]), which
// this reorders; q = 0.5 is the median (the upper middle for an even count).
// T{} (0) for no values. Linear time (std::nth_element).
template <typename T>
T QuantileInPlace(std::span<T> values, double q) {
  if (values.empty()) return T{};
  const auto k = static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(values.size() - 1) + 0.5);
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[static_cast<std::size_t>(k)];
}

}  // namespace sltune::core
