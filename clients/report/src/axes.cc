#include "sltune/report/axes.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "sltune/report/canvas.h"
#include "sltune/report/numbers.h"
#include "sltune/report/palette.h"

namespace sltune::report {
namespace {

double Scaled(double v, bool log) { return log ? std::log10(std::max(v, 1e-12)) : v; }

// Where v lies between lo and hi, 0..1 (0.5 for an empty range).
double Fraction(double v, double lo, double hi, bool log) {
  const double a = Scaled(lo, log), b = Scaled(hi, log);
  return b > a ? std::clamp((Scaled(v, log) - a) / (b - a), 0.0, 1.0) : 0.5;
}

}  // namespace

const cv::Scalar& SeriesColour(std::size_t series) {
  static const cv::Scalar kPalette[kPaletteSize] = {
      {180, 80, 20},  {40, 120, 230},  {60, 160, 60},   {40, 40, 200},  {160, 90, 150},
      {60, 100, 140}, {180, 110, 220}, {128, 128, 128}, {20, 170, 190}, {170, 170, 0}};
  return kPalette[series % kPaletteSize];
}

cv::Point Axes::Map(double x, double y) const {
  const double tx = Fraction(x, x_lo, x_hi, log_x), ty = Fraction(y, y_lo, y_hi, log_y);
  return {area.x + static_cast<int>(std::lround(tx * (area.width - 1))),
          area.y + area.height - 1 - static_cast<int>(std::lround(ty * (area.height - 1)))};
}

std::vector<double> LinearTicks(double lo, double hi) {
  const double span = hi - lo;
  if (!(span > 0)) return {lo};
  const double raw = span / 6, magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  std::vector<double> ticks;
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * span; t += step)
    ticks.push_back(std::fabs(t) < 1e-12 * std::max(1.0, step) ? 0 : t);
  return ticks;
}

std::vector<double> LogTicks(double lo, double hi, std::size_t most) {
  std::vector<double> ticks;
  if (!(lo > 0) || !(hi >= lo)) return ticks;
  for (double decade = std::pow(10.0, std::floor(std::log10(lo))); decade <= hi; decade *= 10)
    for (double m : {1.0, 2.0, 5.0})
      if (m * decade >= lo * (1 - 1e-9) && m * decade <= hi * (1 + 1e-9))
        ticks.push_back(m * decade);
  if (ticks.size() > most) {  // too many for the axis: the powers of ten only
    std::vector<double> powers;
    for (double t : ticks)
      if (std::fabs(std::log10(t) - std::round(std::log10(t))) < 1e-9) powers.push_back(t);
    ticks = powers;
  }
  return ticks;
}

// A tick label needs about 40 pixels across and 16 up.
std::vector<double> Axes::XTicks() const {
  return log_x ? LogTicks(x_lo, x_hi, static_cast<std::size_t>(std::max(2, area.width / 40)))
               : LinearTicks(x_lo, x_hi);
}
std::vector<double> Axes::YTicks() const {
  return log_y ? LogTicks(y_lo, y_hi, static_cast<std::size_t>(std::max(2, area.height / 16)))
               : LinearTicks(y_lo, y_hi);
}

std::string TickText(double value) {
  if (value == 0) return "0";
  if (std::fabs(value) >= 10000 || std::fabs(value) < 1e-3) return Printed("%.0e", value);
  return Printed("%g", value);
}

void Axes::Draw(cv::Mat& canvas, const std::string& x_label, const std::string& y_label,
                double tick_scale) const {
  const int bottom = area.y + area.height - 1, right = area.x + area.width - 1;
  for (double t : XTicks()) {
    const int x = Map(t, y_lo).x;
    cv::line(canvas, {x, area.y}, {x, bottom}, kGridGrey, 1);
    const std::string text = TickText(t);
    Text(canvas, text, {x - TextWidth(text, tick_scale) / 2, bottom + 17}, tick_scale);
  }
  for (double t : YTicks()) {
    const int y = Map(x_lo, t).y;
    cv::line(canvas, {area.x, y}, {right, y}, kGridGrey, 1);
    const std::string text = TickText(t);
    Text(canvas, text, {area.x - 8 - TextWidth(text, tick_scale), y + 4}, tick_scale);
  }
  cv::rectangle(canvas, area, kFrameGrey, 1);
  const double label_scale = tick_scale + 0.06;
  Text(canvas, x_label,
       {area.x + area.width / 2 - TextWidth(x_label, label_scale) / 2, bottom + 37}, label_scale);
  Text(canvas, y_label, {area.x, area.y - 8}, label_scale);
}

void Axes::Polyline(cv::Mat& canvas, const std::vector<std::pair<double, double>>& points,
                    const cv::Scalar& colour, int thickness) const {
  std::vector<cv::Point> pixels;
  pixels.reserve(points.size());
  for (const auto& [x, y] : points)
    if (std::isfinite(x) && std::isfinite(y)) pixels.push_back(Map(x, y));
  if (pixels.size() >= 2) cv::polylines(canvas, pixels, false, colour, thickness, cv::LINE_AA);
}

std::pair<double, double> DataRange(const std::vector<double>& values, bool log) {
  double lo = INFINITY, hi = -INFINITY;
  for (double v : values)
    if (std::isfinite(v) && (!log || v > 0)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) return log ? std::pair{1.0, 10.0} : std::pair{0.0, 1.0};
  if (log) {
    lo = std::pow(10.0, std::floor(std::log10(lo) * 4) / 4);
    hi = std::pow(10.0, std::ceil(std::log10(hi) * 4) / 4);
    if (hi <= lo) hi = lo * 10;
  } else if (hi <= lo) {
    hi = lo + 1;
  }
  return {lo, hi};
}

}  // namespace sltune::report
