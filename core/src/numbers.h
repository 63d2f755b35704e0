// Internal: numeric constants shared by core's sources.
#pragma once

#include <limits>

namespace sltune::core {

// The "no value" of columns and scores (undecided, no ground truth).
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace sltune::core
