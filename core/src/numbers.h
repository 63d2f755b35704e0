// Internal: numeric constants and helpers shared by core's sources.
#pragma once

#include <cstdint>
#include <limits>

namespace sltune::core {

// The "no value" of columns and scores (undecided, no ground truth).
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

// Multiples of `interval` (> 0) in [begin, end): the iterations of a schedule
// (cost.cc's capture counts, eta.cc's phases still to run).
inline std::int64_t Multiples(int begin, int end, int interval) {
  if (end <= begin) return 0;
  const auto up_to = [interval](int x) {  // multiples in [0, x)
    return x <= 0 ? std::int64_t{0} : (static_cast<std::int64_t>(x) + interval - 1) / interval;
  };
  return up_to(end) - up_to(begin);
}

}  // namespace sltune::core
