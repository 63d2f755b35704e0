#include "sltune/report/colour_scale.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "sltune/report/axes.h"
#include "sltune/report/canvas.h"

namespace sltune::report {
namespace {

// OpenCV's turbo colour map, level 0..255, computed once.
const std::array<cv::Vec3b, 256>& TurboLevels() {
  static const std::array<cv::Vec3b, 256> levels = [] {
    cv::Mat ramp(1, 256, CV_8U), coloured;
    for (int i = 0; i < 256; ++i) ramp.at<unsigned char>(0, i) = static_cast<unsigned char>(i);
    cv::applyColorMap(ramp, coloured, cv::COLORMAP_TURBO);
    std::array<cv::Vec3b, 256> out;
    for (int i = 0; i < 256; ++i) out[static_cast<std::size_t>(i)] = coloured.at<cv::Vec3b>(0, i);
    return out;
  }();
  return levels;
}

}  // namespace

cv::Vec3b ColourScale::ColourOf(double value) const {
  const double fraction = hi > lo ? std::clamp((value - lo) / (hi - lo), 0.0, 1.0) : 0.0;
  return TurboLevels()[static_cast<std::size_t>(std::lround(fraction * 255.0))];
}

void DrawColourBar(cv::Mat& canvas, const ColourScale& scale, cv::Rect area,
                   const std::string& label, int steps, double text_scale) {
  const int bottom = area.y + area.height - 1, right = area.x + area.width;
  for (int y = 0; y < area.height; ++y) {
    const double value =
        scale.lo + (scale.hi - scale.lo) * (1.0 - static_cast<double>(y) / (area.height - 1));
    const cv::Vec3b c = scale.ColourOf(value);
    cv::line(canvas, {area.x, area.y + y}, {right, area.y + y}, cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(canvas, {area.x, area.y}, {right, bottom}, kBlack);
  for (int t = 0; t <= steps; ++t) {
    const double value = scale.lo + (scale.hi - scale.lo) * t / steps;
    const int y =
        area.y +
        static_cast<int>(std::lround((1.0 - static_cast<double>(t) / steps) * (area.height - 1)));
    cv::line(canvas, {right, y}, {right + 5, y}, kBlack);
    std::string text = TickText(value);
    if (t == steps)
      text = (scale.open_top ? ">=" : "") + text + (scale.unit.empty() ? "" : " " + scale.unit);
    Text(canvas, text, {right + 8, y + 5}, text_scale);
  }
  Text(canvas, label, {area.x - 5, bottom + 19}, text_scale);
}

void DrawSwatch(cv::Mat& canvas, cv::Point at, const cv::Scalar& colour, const std::string& text,
                double text_scale) {
  cv::rectangle(canvas, {at.x, at.y - 14}, {at.x + 14, at.y}, colour, cv::FILLED);
  Text(canvas, text, {at.x + 20, at.y - 2}, text_scale);
}

}  // namespace sltune::report
