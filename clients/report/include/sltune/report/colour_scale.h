// A continuous colour scale for a map of one quantity (OpenCV's turbo colours,
// blue for low to red for high), its bar with ticks in the quantity's unit, and
// the swatches that explain the colours a map uses for its pixels without a value.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace sltune::report {

struct ColourScale {
  double lo = 0, hi = 1;
  std::string unit;       // printed after the top tick, e.g. "mm"
  bool open_top = false;  // values above hi are drawn (and their tick labelled ">=hi")

  // Turbo's level round((v - lo) / (hi - lo) * 255), v clamped into [lo, hi].
  // Not for NaN: a map draws its missing values in a colour of its own (kNoValue).
  cv::Vec3b ColourOf(double value) const;
};

// The bar in `area`, hi at the top, framed; `steps` + 1 ticks at even steps
// right of it, labelled TickText(value) and, at the top, with the unit (">="
// before it when the scale is open at the top); `label` under the bar.
void DrawColourBar(cv::Mat& canvas, const ColourScale& scale, cv::Rect area,
                   const std::string& label, int steps = 5, double text_scale = 0.42);

// A filled 15 x 15 square of `colour`, its bottom left at `at`, and `text` right of it.
void DrawSwatch(cv::Mat& canvas, cv::Point at, const cv::Scalar& colour, const std::string& text,
                double text_scale = 0.45);

}  // namespace sltune::report
