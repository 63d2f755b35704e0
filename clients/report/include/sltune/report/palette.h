// The one palette of the pictures (BGR): series i is colour i % kPaletteSize,
// so a factor, a pattern or a run keeps its colour from plot to plot.
#pragma once

#include <cstddef>
#include <opencv2/core.hpp>

namespace sltune::report {

inline constexpr std::size_t kPaletteSize = 10;

const cv::Scalar& SeriesColour(std::size_t series);

}  // namespace sltune::report
