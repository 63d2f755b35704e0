// The one range check of every layer: "FIELD must be in RANGE, got VALUE",
// with numbers formatted by FormatNumber (integers as integers). The ranges
// themselves are named in limits.h.
#pragma once

#include <string_view>

#include "sltune/core/limits.h"
#include "sltune/core/status.h"

namespace sltune::core {

// OK when `range` contains `value`; otherwise INVALID_ARGUMENT naming `field`.
Status CheckInRange(std::string_view field, long long value, const IntRange& range);
// NaN and infinities are refused (a RealRange never contains them).
Status CheckInRange(std::string_view field, double value, const RealRange& range);

}  // namespace sltune::core
