#include "sltune/report/value_map.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "sltune/core/quantile.h"
#include "sltune/core/range_check.h"
#include "sltune/report/canvas.h"

namespace sltune::report {

namespace {

constexpr int kTitleBand = 40, kSwatchBand = 36, kBarMargin = 170, kSideMargin = 10;

}  // namespace

std::pair<double, double> QuantileRange(std::span<const float> values, double low, double high) {
  std::vector<float> finite;
  finite.reserve(values.size());
  for (float v : values)
    if (std::isfinite(v)) finite.push_back(v);
  if (finite.empty()) return {0.0, 1.0};
  double lo = core::QuantileInPlace(std::span<float>(finite), low);
  double hi = core::QuantileInPlace(std::span<float>(finite), high);
  if (!(hi > lo)) {  // one value: a range around it
    const double half = std::max(0.5, std::abs(lo) * 1e-3);
    lo -= half;
    hi += half;
  }
  return {lo, hi};
}

core::StatusOr<std::string> ValueMapPng(std::span<const float> values, int width, int height,
                                        const ColourScale& scale, const std::string& title,
                                        const std::string& no_value_text) {
  const core::IntRange side{1, kMaxValueMapSide};
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("map width", width, side));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("map height", height, side));
  if (values.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height))
    return core::InvalidArgument("map: " + std::to_string(values.size()) + " values for " + std::to_string(width) +
                                 " x " + std::to_string(height) + " pixels");
  const int canvas_width = kSideMargin + std::max(width, 320) + kBarMargin;
  const int canvas_height = kTitleBand + std::max(height, 200) + kSwatchBand;
  cv::Mat canvas = Canvas(canvas_width, canvas_height, title, {kSideMargin, 26}, 0.55);
  const cv::Vec3b no_value(static_cast<uchar>(kNoValue[0]), static_cast<uchar>(kNoValue[1]),
                           static_cast<uchar>(kNoValue[2]));
  for (int y = 0; y < height; ++y) {
    cv::Vec3b* row = canvas.ptr<cv::Vec3b>(kTitleBand + y) + kSideMargin;
    const float* in = values.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(width);
    for (int x = 0; x < width; ++x) row[x] = std::isfinite(in[x]) ? scale.ColourOf(in[x]) : no_value;
  }
  const int bar_height = std::max(height, 200) - 30;
  DrawColourBar(canvas, scale, cv::Rect(kSideMargin + std::max(width, 320) + 20, kTitleBand + 8, 20, bar_height),
                "", 4);
  DrawSwatch(canvas, {kSideMargin, kTitleBand + std::max(height, 200) + 24}, kNoValue, no_value_text);
  return EncodePng(canvas);
}

}  // namespace sltune::report
