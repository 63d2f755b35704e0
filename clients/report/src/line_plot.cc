#include "sltune/report/line_plot.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "sltune/report/axes.h"
#include "sltune/report/canvas.h"
#include "sltune/report/palette.h"

namespace sltune::report {
namespace {

std::vector<double> AllOf(const LinePlot& plot, bool x) {
  std::vector<double> values;
  for (const Series& s : plot.series)
    values.insert(values.end(), (x ? s.x : s.y).begin(), (x ? s.x : s.y).end());
  return values;
}

}  // namespace

std::string LinePlotPng(const LinePlot& plot) {
  cv::Mat canvas = Canvas(900, 500, plot.title, {70, 25}, 0.6);
  Axes axes;
  axes.area = {80, 55, 560, 385};
  axes.log_y = plot.log_y;
  std::tie(axes.x_lo, axes.x_hi) = DataRange(AllOf(plot, true), false);
  std::tie(axes.y_lo, axes.y_hi) = DataRange(AllOf(plot, false), plot.log_y);
  axes.Draw(canvas, plot.x_label, plot.y_label, 0.4);
  bool any = false;
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const Series& s = plot.series[i];
    const cv::Scalar& colour = SeriesColour(i);
    std::vector<std::pair<double, double>> points;
    for (std::size_t j = 0; j < std::min(s.x.size(), s.y.size()); ++j)
      points.emplace_back(s.x[j], s.y[j]);
    axes.Polyline(canvas, points, colour, 2);
    if (points.size() == 1)
      cv::circle(canvas, axes.Map(points[0].first, points[0].second), 3, colour, -1, cv::LINE_AA);
    any = any || !points.empty();
    const int y = axes.area.y + 12 + 20 * static_cast<int>(i);
    cv::line(canvas, {660, y - 4}, {680, y - 4}, colour, 2);
    Text(canvas, s.name, {688, y}, 0.42);
  }
  if (!any)
    Text(canvas, "no values",
         {axes.area.x + axes.area.width / 2 - 40, axes.area.y + axes.area.height / 2}, 0.6,
         kNoValue);
  return EncodePng(canvas);
}

}  // namespace sltune::report
