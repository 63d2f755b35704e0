#include "report_plots.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "sltune/report/axes.h"
#include "sltune/report/canvas.h"
#include "sltune/report/palette.h"

namespace sltune::sweep::report_plots {
namespace {

using report::Axes;
using report::kBlack;
using report::kFrameGrey;
using report::kLabelGrey;
using report::SeriesColour;
using report::Text;
using report::TextWidth;

constexpr double kTextScale = 0.42;
const std::string kAccuracyLabel = "pixels with no error (%), test scene";

cv::Mat ReportCanvas(int width, int height, const std::string& title) {
  return report::Canvas(width, height, title, {20, 24}, 0.58);
}

std::size_t IndexOf(const std::vector<std::string>& names, const std::string& name) {
  return static_cast<std::size_t>(std::find(names.begin(), names.end(), name) - names.begin());
}

// The axes of an accuracy plot: a log cost (xs) against the % with no error
// (ys), in tens of percent.
Axes AccuracyAxes(const std::vector<double>& xs, const std::vector<double>& ys) {
  Axes axes;
  axes.area = {80, 50, 700, 500};
  axes.log_x = true;
  std::tie(axes.x_lo, axes.x_hi) = report::DataRange(xs, true);
  const auto [y_lo, y_hi] = report::DataRange(ys, false);
  axes.y_lo = std::max(0.0, std::floor(y_lo / 10) * 10);
  axes.y_hi = std::min(100.0, std::ceil(y_hi / 10) * 10);
  if (axes.y_hi <= axes.y_lo) axes.y_hi = axes.y_lo + 10;
  return axes;
}

void LegendDot(cv::Mat& canvas, int y, const cv::Scalar& colour, const std::string& text) {
  cv::circle(canvas, {805, y - 4}, 5, colour, -1, cv::LINE_AA);
  Text(canvas, text, {818, y}, kTextScale);
}

void LegendLine(cv::Mat& canvas, int y, const cv::Scalar& colour, const std::string& text) {
  cv::line(canvas, {797, y - 4}, {813, y - 4}, colour, 2);
  Text(canvas, text, {818, y}, kTextScale);
}

}  // namespace

std::vector<std::string> IterationFactors(const std::vector<std::string>& factors) {
  std::vector<std::string> out;
  const std::string suffix = "_iterations";
  for (const std::string& f : factors)
    if (f == "iterations" || (f.size() > suffix.size() &&
                              f.compare(f.size() - suffix.size(), suffix.size(), suffix) == 0))
      out.push_back(f);
  return out;
}

std::string ScatterPng(const std::vector<Row>& rows, const std::vector<Row>& references,
                       const std::vector<std::string>& factors, double (*cost)(const Row&),
                       const std::string& x_label, const std::string& title) {
  cv::Mat canvas = ReportCanvas(1000, 620, title);
  std::vector<double> xs, ys;
  for (const std::vector<Row>* set : {&rows, &references})
    for (const Row& r : *set)
      if (cost(r) > 0) xs.push_back(cost(r)), ys.push_back(100 * r.exact);
  const Axes axes = AccuracyAxes(xs, ys);
  axes.Draw(canvas, x_label + " (log scale)", kAccuracyLabel);
  const std::vector<int> front = report_rows::ParetoFront(rows, cost);
  std::vector<std::pair<double, double>> line;
  for (int i : front)
    if (const Row& r = rows[static_cast<std::size_t>(i)]; cost(r) > 0)
      line.emplace_back(cost(r), 100 * r.exact);
  axes.Polyline(canvas, line, kFrameGrey, 2);
  for (const Row& r : rows) {
    if (!(cost(r) > 0)) continue;
    const cv::Point p = axes.Map(cost(r), 100 * r.exact);
    cv::circle(canvas, p, 5, SeriesColour(IndexOf(factors, r.factor)), -1, cv::LINE_AA);
    if (r.is_base) cv::circle(canvas, p, 8, kBlack, 1, cv::LINE_AA);
  }
  for (int i : front) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    if (!(cost(r) > 0)) continue;
    const cv::Point p = axes.Map(cost(r), 100 * r.exact);
    Text(canvas, r.id, {p.x + 7, p.y - 6}, 0.36, kLabelGrey);
  }
  for (const Row& r : references) {
    if (!(cost(r) > 0)) continue;
    const cv::Point p = axes.Map(cost(r), 100 * r.exact);
    cv::rectangle(canvas, {p.x - 5, p.y - 5}, {p.x + 5, p.y + 5}, kBlack, -1, cv::LINE_AA);
    Text(canvas, r.id, {p.x + 8, p.y + 4}, 0.36, kBlack);
  }
  int y = 70;
  for (std::size_t f = 0; f < factors.size(); ++f, y += 22)
    LegendDot(canvas, y, SeriesColour(f), factors[f]);
  if (std::any_of(rows.begin(), rows.end(), [](const Row& r) { return r.is_base; })) {
    cv::circle(canvas, {805, y - 4}, 8, kBlack, 1, cv::LINE_AA);
    Text(canvas, "the base", {818, y}, kTextScale);
    y += 22;
  }
  LegendLine(canvas, y, kFrameGrey, "Pareto front");
  if (!references.empty()) {
    y += 22;
    cv::rectangle(canvas, {800, y - 9}, {810, y + 1}, kBlack, -1, cv::LINE_AA);
    Text(canvas, "reference code, untuned:", {818, y}, kTextScale);
    Text(canvas, "one scan's K captures", {818, y + 16}, kTextScale);
  }
  return report::EncodePng(canvas);
}

namespace {

// A label beside a marker at `p`: the first of four places (right above,
// right below, left above, left below) whose box overlaps no placed label and
// no marker; none, when all four do (the point keeps its marker, unnamed).
std::optional<cv::Rect> PlaceLabel(cv::Point p, int width, const std::vector<cv::Rect>& taken) {
  const cv::Point corners[] = {{p.x + 7, p.y - 16}, {p.x + 7, p.y + 4}, {p.x - 7 - width, p.y - 16},
                               {p.x - 7 - width, p.y + 4}};
  for (const cv::Point& corner : corners) {
    const cv::Rect box(corner.x, corner.y, width, 12);
    if (std::none_of(taken.begin(), taken.end(), [&](const cv::Rect& b) { return (b & box).area() > 0; }))
      return box;
  }
  return std::nullopt;
}

}  // namespace

std::string FrontsPng(const std::vector<Row>& rows, const std::vector<std::string>& families) {
  cv::Mat canvas = ReportCanvas(1000, 620, "Pareto fronts on captures, one per schedule family");
  std::vector<double> xs, ys;
  for (const Row& r : rows)
    if (!r.family.empty() && r.captures > 0)
      xs.push_back(static_cast<double>(r.captures)), ys.push_back(100 * r.exact);
  const Axes axes = AccuracyAxes(xs, ys);
  axes.Draw(canvas, "captures during tuning (log scale)", kAccuracyLabel);
  // Each family's front, then the labels of every front's points, placed
  // clear of the markers of all families and of one another.
  struct FrontPoint {
    cv::Point at;
    std::string id;
  };
  std::vector<FrontPoint> front_points;
  std::vector<cv::Rect> taken;  // markers and placed labels
  for (std::size_t f = 0; f < families.size(); ++f) {
    const cv::Scalar& colour = SeriesColour(f);
    const std::vector<Row> members = report_rows::OfFamily(rows, families[f]);
    for (const Row& r : members)
      if (r.captures > 0) {
        const cv::Point p = axes.Map(static_cast<double>(r.captures), 100 * r.exact);
        cv::circle(canvas, p, 3, colour, 1, cv::LINE_AA);
        taken.emplace_back(p.x - 3, p.y - 3, 7, 7);
      }
    std::vector<std::pair<double, double>> line;
    for (int i : report_rows::ParetoFront(members, report_rows::CapturesCost)) {
      const Row& r = members[static_cast<std::size_t>(i)];
      if (r.captures <= 0) continue;
      line.emplace_back(static_cast<double>(r.captures), 100 * r.exact);
      const cv::Point p = axes.Map(line.back().first, line.back().second);
      cv::circle(canvas, p, 5, colour, -1, cv::LINE_AA);
      taken.emplace_back(p.x - 5, p.y - 5, 11, 11);
      front_points.push_back({p, r.id});
    }
    axes.Polyline(canvas, line, colour, 2);
    LegendLine(canvas, 70 + 22 * static_cast<int>(f), colour, families[f] + " front");
  }
  for (const FrontPoint& point : front_points) {
    const std::optional<cv::Rect> box = PlaceLabel(point.at, TextWidth(point.id, 0.34), taken);
    if (!box) continue;
    Text(canvas, point.id, {box->x, box->y + 10}, 0.34, kLabelGrey);
    taken.push_back(*box);
  }
  Text(canvas, "open circles: every point", {797, 70 + 22 * static_cast<int>(families.size())},
       0.38);
  return report::EncodePng(canvas);
}

std::string IterationsPng(const std::vector<Row>& rows, const std::vector<std::string>& curves) {
  // Wide enough for legends of long factor names ("tuned_iterations: error <= 1 column").
  cv::Mat canvas = ReportCanvas(1120, 520, "accuracy on the test scene against tuning iterations");
  std::vector<std::vector<const Row*>> members(curves.size());
  int most = 1;
  for (std::size_t c = 0; c < curves.size(); ++c) {
    for (const Row& r : rows)
      if (r.factor == curves[c]) members[c].push_back(&r), most = std::max(most, r.iterations);
    std::sort(members[c].begin(), members[c].end(),
              [](const Row* a, const Row* b) { return a->iterations < b->iterations; });
  }
  Axes axes;
  axes.area = {80, 50, 720, 400};
  axes.x_hi = most;
  axes.y_hi = 100;
  axes.Draw(canvas, "iterations", "% of valid pixels");
  int legend = 0;
  for (std::size_t c = 0; c < curves.size(); ++c) {
    for (int series = 0; series < 2; ++series) {
      const cv::Scalar& colour = SeriesColour(2 * c + static_cast<std::size_t>(series));
      std::vector<std::pair<double, double>> points;
      for (const Row* r : members[c])
        points.emplace_back(r->iterations, 100 * (series == 0 ? r->exact : r->within1));
      axes.Polyline(canvas, points, colour, 2);
      for (const auto& [x, y] : points)
        cv::circle(canvas, axes.Map(x, y), 4, colour, -1, cv::LINE_AA);
      const int y = 70 + 22 * legend++;
      cv::line(canvas, {820, y}, {840, y}, colour, 2);
      Text(canvas, curves[c] + (series == 0 ? ": no error" : ": error <= 1 column"), {848, y + 4},
           kTextScale);
    }
  }
  return report::EncodePng(canvas);
}

std::string FactorsPng(const std::vector<Row>& rows, const std::vector<std::string>& factors,
                       const std::vector<std::string>& left_out) {
  std::vector<std::string> shown;
  for (const std::string& f : factors)
    if (std::find(left_out.begin(), left_out.end(), f) == left_out.end()) shown.push_back(f);
  const int columns = 3, panel_w = 320, panel_h = 200;
  const int panel_rows = std::max(1, static_cast<int>((shown.size() + columns - 1) / columns));
  cv::Mat canvas = ReportCanvas(columns * panel_w + 40, 50 + panel_rows * (panel_h + 70),
                                "pixels with no error (%) on the test scene, one factor at a time");
  for (std::size_t f = 0; f < shown.size(); ++f) {
    std::vector<const Row*> values;
    for (const Row& r : rows)
      if (r.factor == shown[f]) values.push_back(&r);
    const int px = 60 + static_cast<int>(f % columns) * panel_w,
              py = 70 + static_cast<int>(f / columns) * (panel_h + 70);
    Axes axes;
    axes.area = {px, py, panel_w - 90, panel_h - 40};
    axes.x_lo = -0.5;
    axes.x_hi = std::max<double>(0.5, static_cast<double>(values.size()) - 0.5);
    std::vector<double> ys;
    for (const Row* r : values) ys.push_back(100 * r->exact);
    const auto [lo, hi] = report::DataRange(ys, false);
    axes.y_lo = std::max(0.0, std::floor((lo - 2) / 5) * 5);
    axes.y_hi = std::min(100.0, std::ceil((hi + 2) / 5) * 5);
    if (axes.y_hi <= axes.y_lo) axes.y_hi = axes.y_lo + 5;
    for (double t : axes.YTicks()) {  // the x axis has no ticks: its values are labelled
      const int y = axes.Map(0, t).y;
      cv::line(canvas, {axes.area.x, y}, {axes.area.x + axes.area.width - 1, y}, report::kGridGrey,
               1);
      const std::string text = report::TickText(t);
      Text(canvas, text, {axes.area.x - 8 - TextWidth(text, 0.36), y + 4}, 0.36);
    }
    cv::rectangle(canvas, axes.area, kFrameGrey, 1);
    Text(canvas, shown[f], {px, py - 10}, 0.46);
    if (values.empty()) {
      Text(canvas, "no results", {px + 60, py + axes.area.height / 2}, 0.46, report::kNoValue);
      continue;
    }
    const cv::Scalar& colour = SeriesColour(IndexOf(factors, shown[f]));  // as in the scatter plots
    std::vector<std::pair<double, double>> points;
    for (std::size_t i = 0; i < values.size(); ++i) {
      points.emplace_back(static_cast<double>(i), 100 * values[i]->exact);
      const cv::Point p = axes.Map(points.back().first, points.back().second);
      const std::string& label = values[i]->value;
      Text(canvas, label,
           {p.x - TextWidth(label, 0.34) / 2,
            axes.area.y + axes.area.height + 14 + 12 * static_cast<int>(i % 2)},
           0.34);
    }
    axes.Polyline(canvas, points, colour, 1);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const cv::Point p = axes.Map(points[i].first, points[i].second);
      cv::circle(canvas, p, 4, colour, -1, cv::LINE_AA);
      if (values[i]->is_base) cv::circle(canvas, p, 7, kBlack, 1, cv::LINE_AA);
    }
  }
  return report::EncodePng(canvas);
}

}  // namespace sltune::sweep::report_plots
