#include "sltune/client/figures.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "drawing.h"
#include "printed.h"

namespace sltune::client {
namespace {

using drawing::kBlack;
const cv::Scalar kGrey(200, 200, 200);
const cv::Scalar kSeriesColours[] = {{180, 80, 20}, {40, 120, 230}, {60, 160, 60}, {40, 40, 200},
                                     {160, 90, 150}, {60, 100, 140}, {180, 110, 220}, {128, 128, 128}};

std::string Number(double value) { return Printed("%.4g", value); }

void Text(cv::Mat& canvas, const std::string& text, cv::Point at, double scale = 0.45,
          const cv::Scalar& colour = kBlack) {
  drawing::Text(canvas, text, at, scale, colour);
}

// A rectangle of the canvas with data ranges: maps data to pixels and draws
// the frame, range labels and polylines.
struct Panel {
  cv::Rect area;
  double x_lo, x_hi, y_lo, y_hi;
  bool log_y = false;

  double Y(double v) const { return log_y ? std::log10(std::max(v, 1e-12)) : v; }
  cv::Point Map(double x, double y) const {
    const double tx = x_hi > x_lo ? (x - x_lo) / (x_hi - x_lo) : 0.5;
    const double lo = Y(y_lo), hi = Y(y_hi);
    const double ty = hi > lo ? (Y(y) - lo) / (hi - lo) : 0.5;
    return {area.x + static_cast<int>(std::lround(tx * (area.width - 1))),
            area.y + area.height - 1 - static_cast<int>(std::lround(std::clamp(ty, 0.0, 1.0) * (area.height - 1)))};
  }
  void Frame(cv::Mat& canvas, const std::string& x_label, const std::string& y_label) const {
    cv::rectangle(canvas, area, kGrey, 1);
    Text(canvas, Number(y_hi), {area.x - 62, area.y + 12});
    Text(canvas, Number(y_lo), {area.x - 62, area.y + area.height});
    Text(canvas, Number(x_lo), {area.x, area.y + area.height + 16});
    const std::string x_end = Number(x_hi);
    Text(canvas, x_end, {area.x + area.width - 8 * static_cast<int>(x_end.size()), area.y + area.height + 16});
    Text(canvas, x_label, {area.x + area.width / 2 - 4 * static_cast<int>(x_label.size()), area.y + area.height + 16});
    Text(canvas, y_label, {area.x + area.width / 2 - 4 * static_cast<int>(y_label.size()), area.y - 5}, 0.45,
         {90, 90, 90});  // above the frame, clear of the curve
  }
  void Polyline(cv::Mat& canvas, const std::vector<std::pair<double, double>>& points, const cv::Scalar& colour) const {
    std::vector<cv::Point> pixels;
    pixels.reserve(points.size());
    for (const auto& [x, y] : points)
      if (std::isfinite(y)) pixels.push_back(Map(x, y));
    if (pixels.size() >= 2) cv::polylines(canvas, pixels, false, colour, 1, cv::LINE_AA);
  }
};

std::vector<float> PatternRow(const v1::PatternSet& patterns, int k) {
  const int n = patterns.num_columns();
  return std::vector<float>(patterns.values().begin() + k * n, patterns.values().begin() + (k + 1) * n);
}

cv::Mat Canvas(int width, int height, const std::string& title) {
  return drawing::Canvas(width, height, title, {70, 22}, 0.6);
}


cv::Mat DrawLossCurve(const Curve& loss, const Curve& heldout_exact, const std::string& title) {
  cv::Mat canvas = Canvas(900, 420, title);
  if (loss.empty()) {
    Text(canvas, "no iterations recorded", {340, 210});
    return canvas;
  }
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& point : loss)
    if (std::isfinite(point.second)) lo = std::min(lo, point.second), hi = std::max(hi, point.second);
  if (!(lo < hi)) hi = lo + 1;
  const double x_lo = loss.front().first, x_hi = std::max(loss.back().first, loss.front().first + 1);
  Panel panel{{80, 40, 760, 330}, x_lo, x_hi, lo, hi};
  panel.Frame(canvas, "iteration", "training loss");
  std::vector<std::pair<double, double>> points;
  for (const auto& [iteration, value] : loss) points.emplace_back(iteration, value);
  panel.Polyline(canvas, points, kSeriesColours[0]);
  if (!heldout_exact.empty()) {
    // Held-out exact fraction on its own 0..1 scale, as dots joined by a line.
    Panel right{panel.area, x_lo, x_hi, 0.0, 1.0};
    std::vector<std::pair<double, double>> exact;
    for (const auto& [iteration, value] : heldout_exact) exact.emplace_back(iteration, value);
    right.Polyline(canvas, exact, kSeriesColours[1]);
    for (const auto& point : exact) cv::circle(canvas, right.Map(point.first, point.second), 3, kSeriesColours[1], -1);
    Text(canvas, "held-out exact (0..1)", {panel.area.x + panel.area.width - 180, panel.area.y + 14}, 0.45,
         kSeriesColours[1]);
  }
  return canvas;
}

cv::Mat DrawPatterns(const v1::PatternSet& patterns, const std::string& title) {
  const int k = std::max(patterns.num_patterns(), 1), n = patterns.num_columns();
  constexpr int kPanelHeight = 110, kGap = 40, kStrip = 16;
  cv::Mat canvas = Canvas(900, 40 + k * (kPanelHeight + kStrip + kGap), title);
  for (int p = 0; p < patterns.num_patterns(); ++p) {
    const int top = 40 + p * (kPanelHeight + kStrip + kGap);
    Panel panel{{80, top, 760, kPanelHeight}, 0, static_cast<double>(std::max(n - 1, 1)), 0.0, 1.0};
    panel.Frame(canvas, "column", "pattern " + std::to_string(p));
    const std::vector<float> row = PatternRow(patterns, p);
    std::vector<std::pair<double, double>> points;
    for (int c = 0; c < n; ++c) points.emplace_back(c, row[static_cast<std::size_t>(c)]);
    panel.Polyline(canvas, points, kSeriesColours[p % 8]);
    // The pattern as projected: a grey strip under its curve.
    for (int x = 0; x < panel.area.width && n > 0; ++x) {
      const int c = std::min(n - 1, x * n / panel.area.width);
      const auto grey =
          static_cast<unsigned char>(std::lround(255.0f * std::clamp(row[static_cast<std::size_t>(c)], 0.0f, 1.0f)));
      cv::line(canvas, {panel.area.x + x, top + kPanelHeight + 20},
               {panel.area.x + x, top + kPanelHeight + 20 + kStrip - 4}, cv::Scalar(grey, grey, grey));
    }
  }
  return canvas;
}

cv::Mat DrawSpectra(const v1::PatternSet& patterns, const std::string& title) {
  const int k = std::max(patterns.num_patterns(), 1), n = patterns.num_columns();
  constexpr int kPanelHeight = 120, kGap = 30;
  cv::Mat canvas = Canvas(900, 40 + k * (kPanelHeight + kGap), title);
  for (int p = 0; p < patterns.num_patterns(); ++p) {
    const std::vector<double> magnitude = MagnitudeSpectrum(PatternRow(patterns, p));
    double hi = 1e-9;
    for (std::size_t f = 1; f < magnitude.size(); ++f) hi = std::max(hi, magnitude[f]);
    Panel panel{{80, 40 + p * (kPanelHeight + kGap), 760, kPanelHeight}, 0.0, 0.5, hi * 1e-4, hi};
    panel.log_y = true;
    panel.Frame(canvas, "cycles per column", "|DFT| of pattern " + std::to_string(p) + " (log)");
    std::vector<std::pair<double, double>> points;
    for (std::size_t f = 1; f < magnitude.size(); ++f)
      points.emplace_back(static_cast<double>(f) / n, std::max(magnitude[f], hi * 1e-4));
    panel.Polyline(canvas, points, kSeriesColours[p % 8]);
  }
  return canvas;
}

}  // namespace

std::vector<double> MagnitudeSpectrum(const std::vector<float>& pattern) {
  const int n = static_cast<int>(pattern.size());
  if (n == 0) return {};
  double mean = 0;
  for (float v : pattern) mean += v;
  mean /= n;
  cv::Mat signal(1, n, CV_64F);
  for (int i = 0; i < n; ++i) signal.at<double>(0, i) = pattern[static_cast<std::size_t>(i)] - mean;
  cv::Mat spectrum;
  cv::dft(signal, spectrum, cv::DFT_COMPLEX_OUTPUT);
  std::vector<double> magnitude(static_cast<std::size_t>(n / 2 + 1));
  for (int f = 0; f <= n / 2; ++f) {
    const cv::Vec2d c = spectrum.at<cv::Vec2d>(0, f);
    magnitude[static_cast<std::size_t>(f)] = std::hypot(c[0], c[1]);
  }
  return magnitude;
}

std::string LossCurvePng(const Curve& loss, const Curve& heldout_exact, const std::string& title) {
  return drawing::EncodePng(DrawLossCurve(loss, heldout_exact, title));
}

std::string PatternsPlotPng(const v1::PatternSet& patterns, const std::string& title) {
  return drawing::EncodePng(DrawPatterns(patterns, title));
}

std::string SpectraPng(const v1::PatternSet& patterns, const std::string& title) {
  return drawing::EncodePng(DrawSpectra(patterns, title));
}

}  // namespace sltune::client
