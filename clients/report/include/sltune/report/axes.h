// A rectangle of a canvas with data ranges: maps data to pixels (either axis
// linear or log10) and draws the frame, tick labels at round values, grid
// lines and the axis labels with their units.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

namespace sltune::report {

struct Axes {
  cv::Rect area;
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
  bool log_x = false, log_y = false;

  // The pixel of (x, y), clamped into the area. A log axis maps v <= 0 to its low end.
  cv::Point Map(double x, double y) const;
  // Round values inside [lo, hi]: steps of 1, 2 or 5 times a power of ten
  // (about six ticks), or 1, 2, 5 per decade on a log axis.
  std::vector<double> XTicks() const;
  std::vector<double> YTicks() const;
  // Grid lines and tick labels at the ticks, the frame, and the labels: x
  // under the area (37 px below it), y above its left corner ("" = none).
  void Draw(cv::Mat& canvas, const std::string& x_label, const std::string& y_label,
            double tick_scale = 0.42) const;
  // The points joined by a line (points with a non-finite y are left out).
  void Polyline(cv::Mat& canvas, const std::vector<std::pair<double, double>>& points,
                const cv::Scalar& colour, int thickness = 1) const;
};

// Ticks of a linear axis over [lo, hi] (see Axes::XTicks).
std::vector<double> LinearTicks(double lo, double hi);
// Ticks of a log axis over [lo, hi], lo > 0: 1, 2 and 5 per decade, or the
// powers of ten only when those are more than `most`.
std::vector<double> LogTicks(double lo, double hi, std::size_t most = 12);
// A tick's text: "0", "%g", or "%.0e" from 10000 on.
std::string TickText(double value);

// The range of the finite values (and, for a log axis, the positive ones):
// a log range widened to quarter decades; an empty or flat range made one
// unit (a decade) wide.
std::pair<double, double> DataRange(const std::vector<double>& values, bool log);

}  // namespace sltune::report
