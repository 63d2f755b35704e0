// A map of one quantity per camera pixel (an error, a disparity) as a picture
// to look at: the map 1:1 under its title, a colour bar in the quantity's unit
// beside it, and the pixels without a value in kNoValue with a swatch that
// says what no value means there. The exact values belong in a data file
// (.npy) next to it; this is only for the eye.
#pragma once

#include <span>
#include <string>
#include <utility>

#include "sltune/core/status.h"
#include "sltune/report/colour_scale.h"

namespace sltune::report {

// Side lengths a map may have, in pixels (a camera's frame).
inline constexpr int kMaxValueMapSide = 16384;

// PNG bytes of `values` (width x height, row-major; NaN and infinities = no
// value) coloured by `scale`. INVALID_ARGUMENT for a side outside
// [1, kMaxValueMapSide] or a size that does not match `values`.
core::StatusOr<std::string> ValueMapPng(std::span<const float> values, int width, int height,
                                        const ColourScale& scale, const std::string& title,
                                        const std::string& no_value_text);

// [lo, hi] of the finite values between the `low` and `high` quantiles (0 .. 1),
// widened to a non-empty range; {0, 1} when no value is finite. Ranges for
// maps whose few outliers would otherwise flatten the rest into one colour.
std::pair<double, double> QuantileRange(std::span<const float> values, double low, double high);

}  // namespace sltune::report
