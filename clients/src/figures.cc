#include "sltune/client/figures.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "sltune/report/axes.h"
#include "sltune/report/canvas.h"
#include "sltune/report/palette.h"
#include "sltune/report/spectrum.h"

namespace sltune::client {
namespace {

using report::Axes;
using report::SeriesColour;

constexpr double kTickScale = 0.42;

std::vector<float> PatternRow(const v1::PatternSet& patterns, int k) {
  const int n = patterns.num_columns();
  return std::vector<float>(patterns.values().begin() + k * n,
                            patterns.values().begin() + (k + 1) * n);
}

cv::Mat FigureCanvas(int width, int height, const std::string& title) {
  return report::Canvas(width, height, title, {70, 22}, 0.6);
}

cv::Mat DrawLossCurve(const Curve& loss, const Curve& heldout_exact, const std::string& title) {
  cv::Mat canvas = FigureCanvas(900, 440, title);
  Axes axes;
  axes.area = {90, 50, 720, 330};
  if (loss.empty()) {
    report::Text(canvas, "no iterations recorded", {340, 210}, 0.6, report::kNoValue);
    return canvas;
  }
  std::vector<double> values;
  for (const auto& point : loss) values.push_back(point.second);
  std::tie(axes.y_lo, axes.y_hi) = report::DataRange(values, false);
  axes.x_lo = loss.front().first;
  axes.x_hi = std::max(loss.back().first, loss.front().first + 1);
  axes.Draw(canvas, "iteration", "training loss", kTickScale);
  std::vector<std::pair<double, double>> points;
  for (const auto& [iteration, value] : loss) points.emplace_back(iteration, value);
  axes.Polyline(canvas, points, SeriesColour(0));
  if (!heldout_exact.empty()) {
    // Held-out exact fraction on its own 0..1 scale, labelled on the right in its colour.
    Axes right = axes;
    right.y_lo = 0;
    right.y_hi = 1;
    const cv::Scalar& colour = SeriesColour(1);
    for (double t : right.YTicks())
      report::Text(canvas, report::TickText(t),
                   {right.area.x + right.area.width + 6, right.Map(axes.x_lo, t).y + 4}, kTickScale,
                   colour);
    std::vector<std::pair<double, double>> exact;
    for (const auto& [iteration, value] : heldout_exact) exact.emplace_back(iteration, value);
    right.Polyline(canvas, exact, colour);
    for (const auto& point : exact)
      cv::circle(canvas, right.Map(point.first, point.second), 3, colour, -1);
    const std::string label = "held-out exact fraction (right scale, 0..1)";
    report::Text(canvas, label,
                 {axes.area.x + axes.area.width - report::TextWidth(label, kTickScale + 0.06),
                  axes.area.y - 8},
                 kTickScale + 0.06, colour);
  }
  return canvas;
}

cv::Mat DrawPatterns(const v1::PatternSet& patterns, const std::string& title) {
  const int k = std::max(patterns.num_patterns(), 1), n = patterns.num_columns();
  // Each panel: the curve, tick labels and axis label under it, then the
  // pattern as projected (a grey strip), then the gap to the next one.
  constexpr int kPanelHeight = 110, kStripTop = 44, kStrip = 12, kPitch = 200;
  cv::Mat canvas = FigureCanvas(900, 50 + k * kPitch, title);
  for (int p = 0; p < patterns.num_patterns(); ++p) {
    const int top = 50 + p * kPitch;
    Axes axes;
    axes.area = {80, top, 760, kPanelHeight};
    axes.x_hi = std::max(n - 1, 1);
    axes.Draw(canvas, "projector column", "pattern " + std::to_string(p) + ": intensity (0..1)",
              kTickScale);
    const std::vector<float> row = PatternRow(patterns, p);
    std::vector<std::pair<double, double>> points;
    for (int c = 0; c < n; ++c) points.emplace_back(c, row[static_cast<std::size_t>(c)]);
    axes.Polyline(canvas, points, SeriesColour(static_cast<std::size_t>(p)));
    const int strip = top + kPanelHeight + kStripTop;
    for (int x = 0; x < axes.area.width && n > 0; ++x) {
      const int c = std::min(n - 1, x * n / axes.area.width);
      const auto grey = static_cast<unsigned char>(
          std::lround(255.0f * std::clamp(row[static_cast<std::size_t>(c)], 0.0f, 1.0f)));
      cv::line(canvas, {axes.area.x + x, strip}, {axes.area.x + x, strip + kStrip - 1},
               cv::Scalar(grey, grey, grey));
    }
    cv::rectangle(canvas, cv::Rect(axes.area.x, strip, axes.area.width, kStrip), report::kFrameGrey,
                  1);
  }
  return canvas;
}

cv::Mat DrawSpectra(const v1::PatternSet& patterns, const std::string& title) {
  const int k = std::max(patterns.num_patterns(), 1), n = patterns.num_columns();
  constexpr int kPanelHeight = 120, kPitch = 185;
  cv::Mat canvas = FigureCanvas(900, 50 + k * kPitch, title);
  for (int p = 0; p < patterns.num_patterns(); ++p) {
    const std::vector<double> magnitude = report::MagnitudeSpectrum(PatternRow(patterns, p));
    double hi = 1e-9;
    for (std::size_t f = 1; f < magnitude.size(); ++f) hi = std::max(hi, magnitude[f]);
    Axes axes;
    axes.area = {80, 50 + p * kPitch, 760, kPanelHeight};
    axes.x_hi = 0.5;
    axes.y_lo = hi * 1e-4;
    axes.y_hi = hi;
    axes.log_y = true;
    axes.Draw(canvas, "frequency (cycles per column)",
              "|DFT| of pattern " + std::to_string(p) + " (log scale)", kTickScale);
    std::vector<std::pair<double, double>> points;
    for (std::size_t f = 1; f < magnitude.size(); ++f)
      points.emplace_back(static_cast<double>(f) / n, std::max(magnitude[f], hi * 1e-4));
    axes.Polyline(canvas, points, SeriesColour(static_cast<std::size_t>(p)));
  }
  return canvas;
}

}  // namespace

std::string LossCurvePng(const Curve& loss, const Curve& heldout_exact, const std::string& title) {
  return report::EncodePng(DrawLossCurve(loss, heldout_exact, title));
}

std::string PatternsPlotPng(const v1::PatternSet& patterns, const std::string& title) {
  return report::EncodePng(DrawPatterns(patterns, title));
}

std::string SpectraPng(const v1::PatternSet& patterns, const std::string& title) {
  return report::EncodePng(DrawSpectra(patterns, title));
}

}  // namespace sltune::client
