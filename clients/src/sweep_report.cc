// sltune sweep report: docs/tradeoffs.md (tables) and its PNG plots (OpenCV,
// like figures.cc) from merged sweep results. Every number in the document
// comes from the results file; the prose around them is fixed.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <optional>
#include <set>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "drawing.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/terminal.h"
#include "sweep.h"
#include "printed.h"

namespace sltune::client::sweep {
namespace {

using json = nlohmann::json;

// ---- numbers as text ----------------------------------------------------------------

std::string Percent(double fraction) { return Printed("%.1f%%", 100 * fraction); }
std::string Seconds(double s) {
  if (!std::isfinite(s)) return "-";
  if (s < 1) return Printed("%.3f s", s);
  if (s < 120) return Printed("%.1f s", s);
  if (s < 7200) return Printed("%.1f min", s / 60);
  return Printed("%.2f h", s / 3600);
}
std::string ValueText(const json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number_integer()) return std::to_string(value.get<long long>());
  if (value.is_number()) return Printed("%g", value.get<double>());
  return value.dump();
}
std::string UtcDate(long long unix_ms) { return PrintedTime(unix_ms, "%Y-%m-%d %H:%M UTC", /*utc=*/true); }

// One result, flattened for tables and plots.
struct Row {
  std::string id, factor, value;
  int iterations = 0;
  double exact = 0, within1 = 0, mean_error = 0;
  long long captures = 0;
  double rig_s = 0, compute_s = 0, decode_s = 0;
  bool is_base = false;
  std::string decoder;
  int num_patterns = 0;
  std::string warning;
  std::string family, state_reason;
  bool has_contrast = false;
  double pattern_min = 0, pattern_max = 0, pattern_std = 0;  // of the patterns' K x N values
  double time_s() const { return rig_s + compute_s; }  // tuning time on a real rig at the stated rate
};

Row ToRow(const json& r) {
  Row row;
  row.id = r.at("id").get<std::string>();
  row.factor = r.at("factor").get<std::string>();
  row.value = ValueText(r.at("value"));
  row.iterations = r.value("iterations", 0);
  const json& m = r.at("metrics");
  row.exact = m.value("exact", 0.0);
  row.within1 = m.value("within1", 0.0);
  row.mean_error = m.value("mean_abs_error", 0.0);
  const json& c = r.at("cost");
  row.captures = c.value("captures", 0LL);
  row.rig_s = c.value("rig_time_s", 0.0);
  row.compute_s = c.value("compute_s", 0.0);
  row.decode_s = c.value("decode_s_per_frame", 0.0);
  row.decoder = r.value("decoder", "");
  row.num_patterns = r.value("num_patterns", 0);
  row.warning = r.value("warning", "");
  row.family = r.value("family", "");
  row.state_reason = r.value("state_reason", "");
  if (r.contains("patterns_contrast") && r["patterns_contrast"].contains("std")) {
    const json& contrast = r.at("patterns_contrast");
    row.has_contrast = true;
    row.pattern_min = contrast.value("min", 0.0);
    row.pattern_max = contrast.value("max", 0.0);
    row.pattern_std = contrast.value("std", 0.0);
  }
  return row;
}

// Indices of the rows on the Pareto front of (cost lower, exact higher),
// ordered by cost.
std::vector<int> ParetoFront(const std::vector<Row>& rows, double (*cost)(const Row&)) {
  std::vector<int> order(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const double ca = cost(rows[static_cast<std::size_t>(a)]), cb = cost(rows[static_cast<std::size_t>(b)]);
    if (ca != cb) return ca < cb;
    return rows[static_cast<std::size_t>(a)].exact > rows[static_cast<std::size_t>(b)].exact;
  });
  std::vector<int> front;
  double best = -1;
  for (int i : order)
    if (rows[static_cast<std::size_t>(i)].exact > best) {
      front.push_back(i);
      best = rows[static_cast<std::size_t>(i)].exact;
    }
  return front;
}
double CapturesCost(const Row& r) { return static_cast<double>(r.captures); }
double TimeCost(const Row& r) { return r.time_s(); }

// The schedule families of the plan's points, in plan order ("" left out).
std::vector<std::string> Families(const std::vector<Row>& rows) {
  std::vector<std::string> families;
  for (const Row& r : rows)
    if (!r.family.empty() && std::find(families.begin(), families.end(), r.family) == families.end())
      families.push_back(r.family);
  return families;
}

std::vector<Row> RowsOf(const std::vector<Row>& rows, const std::string& family) {
  std::vector<Row> out;
  for (const Row& r : rows)
    if (r.family == family) out.push_back(r);
  return out;
}

// The best exact fraction of a family with at most `captures` captures; null when none fits.
const Row* BestWithin(const std::vector<Row>& rows, long long captures) {
  const Row* best = nullptr;
  for (const Row& r : rows)
    if (r.captures <= captures && (!best || r.exact > best->exact)) best = &r;
  return best;
}

// ---- plots ------------------------------------------------------------------------

using drawing::kBlack;
const cv::Scalar kGrey(190, 190, 190), kLightGrey(235, 235, 235);
const cv::Scalar kPalette[] = {{180, 80, 20},  {40, 120, 230}, {60, 160, 60},  {40, 40, 200},  {160, 90, 150},
                               {60, 100, 140}, {180, 110, 220}, {128, 128, 128}, {20, 170, 190}, {170, 170, 0}};

void Text(cv::Mat& canvas, const std::string& text, cv::Point at, double scale = 0.42, const cv::Scalar& colour = kBlack) {
  drawing::Text(canvas, text, at, scale, colour);
}
int TextWidth(const std::string& text, double scale = 0.42) {
  int baseline = 0;
  return cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline).width;
}

std::string TickText(double v) {
  if (v == 0) return "0";
  if (std::fabs(v) >= 10000) return Printed("%.0e", v);
  return Printed("%g", v);
}

struct Axes {
  cv::Rect area;
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
  bool log_x = false;

  double X(double v) const { return log_x ? std::log10(std::max(v, 1e-12)) : v; }
  cv::Point Map(double x, double y) const {
    const double lo = X(x_lo), hi = X(x_hi);
    const double tx = hi > lo ? (X(x) - lo) / (hi - lo) : 0.5;
    const double ty = y_hi > y_lo ? (y - y_lo) / (y_hi - y_lo) : 0.5;
    return {area.x + static_cast<int>(std::lround(std::clamp(tx, 0.0, 1.0) * (area.width - 1))),
            area.y + area.height - 1 - static_cast<int>(std::lround(std::clamp(ty, 0.0, 1.0) * (area.height - 1)))};
  }
  static std::vector<double> LinearTicks(double lo, double hi) {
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
    for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * span; t += step) ticks.push_back(std::fabs(t) < 1e-12 ? 0 : t);
    return ticks;
  }
  std::vector<double> XTicks() const {
    if (!log_x) return LinearTicks(x_lo, x_hi);
    std::vector<double> ticks;
    for (double decade = std::pow(10.0, std::floor(std::log10(x_lo))); decade <= x_hi; decade *= 10)
      for (double m : {1.0, 2.0, 5.0})
        if (m * decade >= x_lo && m * decade <= x_hi) ticks.push_back(m * decade);
    return ticks;
  }
  void Draw(cv::Mat& canvas, const std::string& x_label, const std::string& y_label) const {
    for (double t : XTicks()) {
      const cv::Point p = Map(t, y_lo);
      cv::line(canvas, {p.x, area.y}, {p.x, area.y + area.height - 1}, kLightGrey, 1);
      const std::string text = TickText(t);
      Text(canvas, text, {p.x - TextWidth(text) / 2, area.y + area.height + 16});
    }
    for (double t : LinearTicks(y_lo, y_hi)) {
      const cv::Point p = Map(x_lo, t);
      cv::line(canvas, {area.x, p.y}, {area.x + area.width - 1, p.y}, kLightGrey, 1);
      const std::string text = TickText(t);
      Text(canvas, text, {area.x - 8 - TextWidth(text), p.y + 4});
    }
    cv::rectangle(canvas, area, kGrey, 1);
    Text(canvas, x_label, {area.x + area.width / 2 - TextWidth(x_label, 0.48) / 2, area.y + area.height + 38}, 0.48);
    Text(canvas, y_label, {area.x, area.y - 10}, 0.48);
  }
};

cv::Mat Canvas(int width, int height, const std::string& title) {
  return drawing::Canvas(width, height, title, {20, 24}, 0.58);
}

void Range(const std::vector<double>& values, double* lo, double* hi, bool log) {
  *lo = INFINITY;
  *hi = -INFINITY;
  for (double v : values)
    if (std::isfinite(v) && (!log || v > 0)) *lo = std::min(*lo, v), *hi = std::max(*hi, v);
  if (!std::isfinite(*lo)) *lo = log ? 1 : 0, *hi = log ? 10 : 1;
  if (log) {
    *lo = std::pow(10.0, std::floor(std::log10(*lo) * 4) / 4);
    *hi = std::pow(10.0, std::ceil(std::log10(*hi) * 4) / 4);
    if (*hi <= *lo) *hi = *lo * 10;
  } else if (*hi <= *lo) {
    *hi = *lo + 1;
  }
}

// The axes of an accuracy plot: a log cost (xs) against the % with no error
// (ys), in tens of percent.
Axes AccuracyAxes(const std::vector<double>& xs, const std::vector<double>& ys) {
  Axes axes;
  axes.area = {80, 50, 700, 500};
  axes.log_x = true;
  Range(xs, &axes.x_lo, &axes.x_hi, true);
  double y_lo, y_hi;
  Range(ys, &y_lo, &y_hi, false);
  axes.y_lo = std::max(0.0, std::floor(y_lo / 10) * 10);
  axes.y_hi = std::min(100.0, std::ceil(y_hi / 10) * 10);
  if (axes.y_hi <= axes.y_lo) axes.y_hi = axes.y_lo + 10;
  return axes;
}

// Exact fraction (%) against a cost, one colour per factor, the Pareto front
// as a line with its points labelled.
std::string ScatterPng(const std::vector<Row>& rows, const std::vector<std::string>& factors,
                       double (*cost)(const Row&), const std::string& x_label, const std::string& title) {
  cv::Mat canvas = Canvas(1000, 620, title);
  std::vector<double> xs, ys;
  for (const Row& r : rows)
    if (cost(r) > 0) xs.push_back(cost(r)), ys.push_back(100 * r.exact);
  Axes axes = AccuracyAxes(xs, ys);
  axes.Draw(canvas, x_label + " (log scale)", "pixels with no error (%), test scene");
  std::vector<int> front = ParetoFront(rows, cost);
  std::vector<cv::Point> line;
  for (int i : front)
    if (cost(rows[static_cast<std::size_t>(i)]) > 0)
      line.push_back(axes.Map(cost(rows[static_cast<std::size_t>(i)]), 100 * rows[static_cast<std::size_t>(i)].exact));
  if (line.size() >= 2) cv::polylines(canvas, line, false, kGrey, 2, cv::LINE_AA);
  for (const Row& r : rows) {
    if (!(cost(r) > 0)) continue;
    const auto f = std::find(factors.begin(), factors.end(), r.factor) - factors.begin();
    const cv::Point p = axes.Map(cost(r), 100 * r.exact);
    cv::circle(canvas, p, 5, kPalette[static_cast<std::size_t>(f) % 10], -1, cv::LINE_AA);
    if (r.is_base) cv::circle(canvas, p, 8, kBlack, 1, cv::LINE_AA);
  }
  for (int i : front) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    if (!(cost(r) > 0)) continue;
    const cv::Point p = axes.Map(cost(r), 100 * r.exact);
    Text(canvas, r.id, {p.x + 7, p.y - 6}, 0.36, {70, 70, 70});
  }
  int y = 70;
  for (std::size_t f = 0; f < factors.size(); ++f, y += 22) {
    cv::circle(canvas, {805, y - 4}, 5, kPalette[f % 10], -1, cv::LINE_AA);
    Text(canvas, factors[f], {818, y});
  }
  cv::circle(canvas, {805, y - 4}, 8, kBlack, 1, cv::LINE_AA);
  Text(canvas, "the base", {818, y});
  y += 22;
  cv::line(canvas, {797, y - 4}, {813, y - 4}, kGrey, 2);
  Text(canvas, "Pareto front", {818, y});
  return drawing::EncodePng(canvas);
}

// Each family's Pareto front on captures, on one plot: the old schedule's
// against the new one's.
std::string FrontsPng(const std::vector<Row>& rows, const std::vector<std::string>& families) {
  cv::Mat canvas = Canvas(1000, 620, "Pareto fronts on captures, one per schedule family");
  std::vector<double> xs, ys;
  for (const Row& r : rows)
    if (!r.family.empty() && r.captures > 0) xs.push_back(static_cast<double>(r.captures)), ys.push_back(100 * r.exact);
  Axes axes = AccuracyAxes(xs, ys);
  axes.Draw(canvas, "captures during tuning (log scale)", "pixels with no error (%), test scene");
  std::vector<cv::Rect> labels;  // placed so far: a label that would overlap one is left out
  for (std::size_t f = 0; f < families.size(); ++f) {
    const cv::Scalar colour = kPalette[f % 10];
    const std::vector<Row> members = RowsOf(rows, families[f]);
    for (const Row& r : members)
      if (r.captures > 0) cv::circle(canvas, axes.Map(static_cast<double>(r.captures), 100 * r.exact), 3, colour, 1, cv::LINE_AA);
    std::vector<cv::Point> line;
    for (int i : ParetoFront(members, CapturesCost)) {
      const Row& r = members[static_cast<std::size_t>(i)];
      if (r.captures <= 0) continue;
      const cv::Point p = axes.Map(static_cast<double>(r.captures), 100 * r.exact);
      line.push_back(p);
      cv::circle(canvas, p, 5, colour, -1, cv::LINE_AA);
      const cv::Rect box(p.x + 7, p.y - 16, TextWidth(r.id, 0.34), 12);
      if (std::none_of(labels.begin(), labels.end(), [&](const cv::Rect& b) { return (b & box).area() > 0; })) {
        Text(canvas, r.id, {p.x + 7, p.y - 6}, 0.34, {70, 70, 70});
        labels.push_back(box);
      }
    }
    if (line.size() >= 2) cv::polylines(canvas, line, false, colour, 2, cv::LINE_AA);
    const int y = 70 + 22 * static_cast<int>(f);
    cv::line(canvas, {797, y - 4}, {813, y - 4}, colour, 2);
    Text(canvas, families[f] + " front", {818, y});
  }
  Text(canvas, "open circles: every point", {797, 70 + 22 * static_cast<int>(families.size())}, 0.38);
  return drawing::EncodePng(canvas);
}

// Accuracy against iterations (the iteration factor): no error and within 1.
std::string IterationsPng(const std::vector<Row>& rows) {
  cv::Mat canvas = Canvas(1000, 520, "accuracy on the test scene against tuning iterations (one session's checkpoints)");
  // The paper's schedule (factor "iterations") and, when the plan has it, the tuned one.
  const char* factors[] = {"iterations", "tuned_iterations"};
  std::vector<const Row*> curves[2];
  int most = 1;
  for (int c = 0; c < 2; ++c) {
    for (const Row& r : rows)
      if (r.factor == factors[c]) curves[c].push_back(&r), most = std::max(most, r.iterations);
    std::sort(curves[c].begin(), curves[c].end(), [](const Row* a, const Row* b) { return a->iterations < b->iterations; });
  }
  Axes axes;
  axes.area = {80, 50, 720, 400};
  axes.x_lo = 0;
  axes.x_hi = most;
  axes.y_lo = 0;
  axes.y_hi = 100;
  axes.Draw(canvas, "iterations", "% of valid pixels");
  int legend = 0;
  for (int c = 0; c < 2; ++c) {
    if (curves[c].empty()) continue;
    for (int series = 0; series < 2; ++series) {
      const cv::Scalar colour = kPalette[2 * c + series];
      std::vector<cv::Point> points;
      for (const Row* r : curves[c]) points.push_back(axes.Map(r->iterations, 100 * (series == 0 ? r->exact : r->within1)));
      if (points.size() >= 2) cv::polylines(canvas, points, false, colour, 2, cv::LINE_AA);
      for (const cv::Point& p : points) cv::circle(canvas, p, 4, colour, -1, cv::LINE_AA);
      const int y = 70 + 22 * legend++;
      cv::line(canvas, {820, y}, {840, y}, colour, 2);
      Text(canvas, std::string(c == 0 ? "" : "tuned: ") + (series == 0 ? "no error" : "error <= 1 column"), {848, y + 4});
    }
  }
  return drawing::EncodePng(canvas);
}

// Small multiples: exact (%) per value of each factor, the base value ringed.
std::string FactorsPng(const std::vector<Row>& rows, const std::vector<std::string>& factors) {
  std::vector<std::string> shown;
  for (const std::string& f : factors)
    if (f != "iterations") shown.push_back(f);
  const int columns = 3, panel_w = 320, panel_h = 200;
  const int panel_rows = std::max(1, static_cast<int>((shown.size() + columns - 1) / columns));
  cv::Mat canvas = Canvas(columns * panel_w + 40, 50 + panel_rows * (panel_h + 70),
                          "pixels with no error (%) on the test scene, one factor at a time");
  for (std::size_t f = 0; f < shown.size(); ++f) {
    std::vector<const Row*> values;
    for (const Row& r : rows)
      if (r.factor == shown[f]) values.push_back(&r);
    const int px = 60 + static_cast<int>(f % columns) * panel_w, py = 70 + static_cast<int>(f / columns) * (panel_h + 70);
    Axes axes;
    axes.area = {px, py, panel_w - 90, panel_h - 40};
    axes.x_lo = -0.5;
    axes.x_hi = std::max<double>(0.5, static_cast<double>(values.size()) - 0.5);
    std::vector<double> ys;
    for (const Row* r : values) ys.push_back(100 * r->exact);
    double lo, hi;
    Range(ys, &lo, &hi, false);
    axes.y_lo = std::max(0.0, std::floor((lo - 2) / 5) * 5);
    axes.y_hi = std::min(100.0, std::ceil((hi + 2) / 5) * 5);
    if (axes.y_hi <= axes.y_lo) axes.y_hi = axes.y_lo + 5;
    for (double t : Axes::LinearTicks(axes.y_lo, axes.y_hi)) {
      const cv::Point p = axes.Map(0, t);
      cv::line(canvas, {axes.area.x, p.y}, {axes.area.x + axes.area.width - 1, p.y}, kLightGrey, 1);
      Text(canvas, TickText(t), {axes.area.x - 8 - TextWidth(TickText(t), 0.36), p.y + 4}, 0.36);
    }
    cv::rectangle(canvas, axes.area, kGrey, 1);
    Text(canvas, shown[f], {px, py - 10}, 0.46);
    std::vector<cv::Point> points;
    for (std::size_t i = 0; i < values.size(); ++i) {
      const cv::Point p = axes.Map(static_cast<double>(i), 100 * values[i]->exact);
      points.push_back(p);
      const std::string label = values[i]->value;
      Text(canvas, label, {p.x - TextWidth(label, 0.34) / 2, axes.area.y + axes.area.height + 14 + 12 * static_cast<int>(i % 2)},
           0.34);
    }
    // The same colour per factor as in the scatter plots.
    const auto colour = kPalette[static_cast<std::size_t>(std::find(factors.begin(), factors.end(), shown[f]) - factors.begin()) % 10];
    if (points.size() >= 2) cv::polylines(canvas, points, false, colour, 1, cv::LINE_AA);
    for (std::size_t i = 0; i < points.size(); ++i) {
      cv::circle(canvas, points[i], 4, colour, -1, cv::LINE_AA);
      if (values[i]->is_base) cv::circle(canvas, points[i], 7, kBlack, 1, cv::LINE_AA);
    }
  }
  return drawing::EncodePng(canvas);
}

// ---- the document -----------------------------------------------------------------------

std::string RelativeLink(const std::filesystem::path& from_dir, const std::filesystem::path& target) {
  return std::filesystem::absolute(target).lexically_normal().lexically_relative(
                                                 std::filesystem::absolute(from_dir).lexically_normal())
      .generic_string();
}

std::string ContrastText(const Row& r) {
  return r.has_contrast ? Printed("[%.2f, %.2f], %.2f", r.pattern_min, r.pattern_max, r.pattern_std) : "";
}

std::vector<std::string> TableRow(const Row& r) {
  return {r.value + (r.is_base ? " (base)" : ""),
          std::to_string(r.iterations),
          Percent(r.exact),
          Percent(r.within1),
          Printed("%.2f", r.mean_error),
          std::to_string(r.captures),
          Seconds(r.rig_s),
          Seconds(r.compute_s),
          Printed("%.3f s", r.decode_s),
          ContrastText(r)};
}

const std::vector<std::string> kHeader = {"value", "iterations", "no error", "within 1", "mean error (columns)",
                                          "captures", "rig time @ rate", "compute", "decode / frame",
                                          "patterns: range, std"};

std::map<std::string, std::string> FactorTitles() {
  return {{"num_patterns", "K, the number of patterns"},
          {"decoder", "decoder (trained with its patterns)"},
          {"iterations", "iterations (checkpoints of one session)"},
          {"jacobian_stride", "Jacobian stride B"},
          {"jacobian_interval", "Jacobian refresh interval (iterations)"},
          {"jacobian_samples", "probe samples (captures averaged per Jacobian probe)"},
          {"ground_truth_interval", "ground-truth refresh interval (iterations)"},
          {"minibatch_fraction", "minibatch fraction (of the training rows)"},
          {"column_window", "decode column window (the base session's patterns and decoder)"},
          {"preset", "presets (TuningSpec.preset, their own settings)"},
          {"tuned_iterations", "iterations of the tuned schedule (checkpoints of one session)"},
          {"ladder", "what each change bought (cumulative, each a session of the same length)"},
          {"tuned_preset", "the presets of the tuned schedule (TuningSpec.preset)"}};
}

}  // namespace

std::vector<std::filesystem::path> WriteReport(const json& merged, const std::filesystem::path& doc,
                                               const std::filesystem::path& figures) {
  if (merged.value("format", "") != kResultsFormat)
    throw CommandError(ExitCode::kInvalid, "sweep report: not a merged sweep results file (format \"" +
                                               std::string(kResultsFormat) + "\"): run sltune sweep merge first");
  const Plan plan = ParsePlan(merged.at("plan"), "merged plan");
  std::vector<Row> rows;
  for (const json& r : merged.at("points")) rows.push_back(ToRow(r));
  // The base: the points trained with the base spec itself, at the end, full window.
  for (Row& row : rows) {
    const int p = plan.FindPoint(row.id);
    if (p < 0) continue;
    const sweep::Point& point = plan.points[static_cast<std::size_t>(p)];
    row.is_base = point.use_base && point.effective_spec == plan.base && point.checkpoint < 0 && point.min_column < 0 &&
                  point.max_column < 0;
  }
  std::vector<std::string> factors;
  for (const sweep::Point& p : plan.points)
    if (std::find(factors.begin(), factors.end(), p.factor) == factors.end()) factors.push_back(p.factor);

  MakeDirectory(figures);
  if (!doc.parent_path().empty()) MakeDirectory(doc.parent_path());
  std::vector<std::filesystem::path> written;
  auto write = [&](const std::string& name, const std::string& bytes) {
    WriteFile(figures / name, bytes);
    written.push_back(figures / name);
  };
  const std::string rate = Printed("%g", plan.capture_rate_hz);
  write("results.json", merged.dump(2) + "\n");
  write("accuracy_vs_captures.png", ScatterPng(rows, factors, CapturesCost, "captures during tuning",
                                               "accuracy against captures (each point one setting; grey: Pareto front)"));
  write("accuracy_vs_time.png",
        ScatterPng(rows, factors, TimeCost, "tuning time: captures at " + rate + " Hz + compute (s)",
                   "accuracy against tuning time on a " + rate + " Hz rig (grey: Pareto front)"));
  write("iterations.png", IterationsPng(rows));
  write("factors.png", FactorsPng(rows, factors));
  const std::vector<std::string> families = Families(rows);
  if (families.size() >= 2) write("fronts_vs_captures.png", FrontsPng(rows, families));
  std::string decode_repeats = "1";
  if (!merged.at("points").empty())
    decode_repeats = std::to_string(merged["points"][0].at("cost").value("decode_repeats", 1));
  const std::string link = RelativeLink(doc.parent_path().empty() ? "." : doc.parent_path(), figures);

  // Facts about the run.
  long long first_start = 0, last_end = 0;
  double wall = 0;
  unsigned cpus = 0;
  std::vector<std::string> slice_names;
  bool all_finished = true;
  std::string load_text;  // "a -> b on slice i/n", when recorded
  for (const json& s : merged.at("slices")) {
    slice_names.push_back(s.value("slice", "?"));
    all_finished = all_finished && s.contains("finished_unix_ms");
    if (s.contains("load_start") || s.contains("load_end"))
      load_text += (load_text.empty() ? "" : ", ") + Printed("%.1f", s.value("load_start", 0.0)) + " at the start and " +
                   Printed("%.1f", s.value("load_end", 0.0)) + " at the end of slice " + s.value("slice", "?");
    const long long start = s.value("started_unix_ms", 0LL), end = s.value("finished_unix_ms", 0LL);
    if (start && (!first_start || start < first_start)) first_start = start;
    last_end = std::max(last_end, end);
    wall = std::max(wall, s.value("wall_s", 0.0));
    cpus = std::max(cpus, s.value("host_cpus", 0u));
  }
  const int sessions_at_once = MostSessionsAtOnce(merged.at("slices"));
  std::sort(slice_names.begin(), slice_names.end());
  std::string slices_text;
  for (const auto& s : slice_names) slices_text += (slices_text.empty() ? "" : ", ") + s;

  std::string md;
  md += "# Trade-offs: accuracy against cost, one factor at a time\n\n";
  md += "<!-- Generated by `sltune sweep report` from " + link +
        "/results.json; do not edit by hand: rerun the commands below. -->\n\n";
  md += "How accurate are the tuned patterns on a scene the optimiser never saw, and what did that cost? Each "
        "setting below was changed alone around a stated base, tuned as one sltuned session on `" +
        plan.train_rig + "` and scored on `" + plan.test_rig + "` with the session's own decoder (the "
        "simulator's truth). Everything in the tables and plots is measured by the run that wrote `" + link +
        "/results.json`.\n\n";
  md += "## Reproducing it\n\n";
  md += "```sh\n";
  md += "cmake --build build -j2 --target sltune sltuned\n";
  md += "bash deploy/sweep.sh                # run (private daemon), merge, report: this page\n";
  md += "# or on Slurm: the commands in deploy/slurm/sweep.sbatch's header; without a cluster, a private\n";
  md += "# single-node Slurm on localhost runs them (Debian's slurmctld, slurmd, munge; docs/deployment.md):\n";
  md += "#   /usr/bin/python3 tests/python/slurm_cluster.py -- bash -c 'COMMANDS'\n";
  md += "# or by hand, e.g. in two slices that could run on two machines:\n";
  md += "build/bin/sltune sweep run --slice 0/2 --out sweep-out/0 --parallel 2\n";
  md += "build/bin/sltune sweep run --slice 1/2 --out sweep-out/1 --parallel 2\n";
  md += "build/bin/sltune sweep merge sweep-out/0 sweep-out/1 -o sweep-out/merged.json\n";
  md += "build/bin/sltune sweep report sweep-out/merged.json --doc docs/tradeoffs.md --figures docs/tradeoffs\n";
  md += "```\n\n";
  md += "On a cluster the same slices run unchanged, then one `sltune sweep merge` of the slices' directories. "
        "`deploy/slurm/sweep.sbatch` is an array job (slice `$SLURM_ARRAY_TASK_ID/N`); its header has the "
        "submission and the dependent merge job. It has run on a real single-node Slurm 22.05 (Debian 12's "
        "slurmctld, slurmd and munge on localhost, `tests/python/test_slurm.py` in the README's test command): "
        "an array of 2 over a small plan on `sim:board`, task 0 requeued mid-run and resumed, then the merge job. "
        "The merged results equal the unsliced run's. `deploy/k8s/sweep-job.yaml` is an Indexed Job (slice "
        "`$JOB_COMPLETION_INDEX/N`), with `sweep-merge.yaml`; both were validated offline against the Job API, "
        "not run (`deploy/k8s/README.md`). `sltune sweep plan` prints the points. A run is resumable: points "
        "with a result file are skipped.\n\n";

  md += "## What was measured\n\n";
  md += "- **Plan** `" + plan.name + "` (`" + plan.hash + "`, " + std::to_string(plan.points.size()) + " points in " +
        std::to_string(plan.groups.size()) + " sessions): " + plan.description + "\n";
  md += "- **Base spec** (the daemon's defaults, the paper's settings, except): `" + plan.base.dump() +
        "`. Every other field is at its default (docs/api.md, `TuningSpec`): K = 4, ZNCC-NN_5, 0-tolerance, "
        "RMSprop lr 1e-3 halved every 350 iterations, B = 7, Jacobian every 15 and ground truth every 50 "
        "iterations, one capture per probe, 15% minibatch, seed 1. Points marked (base) are that session.\n";
  if (families.size() >= 2) {
    md += "- **Schedule families**:";
    for (const std::string& f : families) {
      int count = 0;
      for (const Row& r : rows) count += r.family == f;
      md += " `" + f + "` (" + std::to_string(count) + " points)";
    }
    md += ". Points of the first family vary one factor around the base above; the others use their own specs "
          "(`use_base: false`, in `results.json`), and the fronts below compare the families.\n";
  }
  if (plan.iterations_scale != 1)
    md += "- **Iterations scaled** by " + Printed("%g", plan.iterations_scale) + " (`--iterations-scale`).\n";
  md += "- **Accuracy**: on `" + plan.test_rig + "`, the fraction of valid pixels decoded with no error, within 1 "
        "column, and the mean absolute error in columns over decided pixels (`sltune eval`'s metrics).\n";
  md += "- **Captures**: camera images the session took (training images, Jacobian probes, ground truth), "
        "up to the iteration evaluated.\n";
  md += "- **Rig time**: captures / " + rate + " Hz, the paper's HDMI projector-camera rate: what those captures "
        "would take on real devices. The virtual rig renders far faster, so its own capture time is not shown.\n";
  md += "- **Compute**: the session's summed compute phase (loss, gradients, update; `PhaseTimes.compute_s` of "
        "every iteration) as measured here, up to the iteration evaluated.";
  md += " Measured on a " + (cpus ? std::to_string(cpus) + "-core" : std::string("shared")) +
        " machine shared with other work, " + std::to_string(sessions_at_once) +
        (sessions_at_once == 1 ? " session" : " sessions") +
        " at a time: absolute times can move by 2x between runs; compare within a table.\n";
  md += "- **Decode / frame**: wall time the daemon took to decode one frame of the test rig's camera (K "
        "images to a correspondence map, on its compute threads) in `Evaluate` (`EvaluateResponse.decode_s`), "
        "the least of " + decode_repeats + " evaluations, measured while other sessions were training: the "
        "noisiest column.\n";
  md += "- **Time** in the plots: rig time + compute, the time to tune on a real " + rate + " Hz rig with this "
        "machine's compute. Captures are exact and do not depend on the machine; compute and decode times do, "
        "and on a shared machine whose load changes during the run they are comparable only between points run "
        "under similar load (the load averages are below). Prefer the captures for comparisons.\n";
  if (first_start) {
    md += "- **Run**: slices " + slices_text + ", started " + UtcDate(first_start);
    if (all_finished)
      md += ", finished " + UtcDate(last_end) + "; the longest slice took " + Seconds(wall) + " of wall time";
    else
      md += "; not every slice had finished when these results were merged";
    if (!load_text.empty()) md += "; load average (1 min) " + load_text;
    if (const std::string where = SchedulersText(merged.at("slices")); !where.empty()) md += ". Ran under " + where;
    long long first_point = 0, last_point = 0;
    for (const json& r : merged.at("points")) {
      const long long t = r.value("finished_unix_ms", 0LL);
      if (t && (!first_point || t < first_point)) first_point = t;
      last_point = std::max(last_point, t);
    }
    if (first_point)
      md += ". The point results were written between " + UtcDate(first_point) + " and " + UtcDate(last_point) +
            " (a slice that was stopped and resumed records only its last run's wall time)";
    md += ".\n";
  }
  md += "\n";

  const json& missing = merged.at("missing");
  if (!missing.empty()) {
    md += "**Incomplete run:** " + std::to_string(missing.size()) + " of " + std::to_string(plan.points.size()) +
          " points have no result and are left out of the tables and plots:";
    for (const auto& id : missing) md += " `" + id.get<std::string>() + "`";
    md += ".\n\n";
  }

  // Findings: computed, per factor, against the base.
  const Row* base = nullptr;
  for (const Row& r : rows)
    if (r.is_base) base = &r;
  md += "## Findings\n\n";
  md += "Computed from the tables below (best value by pixels with no error; changes against the base):\n\n";
  if (base)
    md += "- The base: " + Percent(base->exact) + " no error, " + Percent(base->within1) + " within 1, mean error " +
          Printed("%.2f", base->mean_error) + " columns, from " + std::to_string(base->captures) + " captures (" +
          Seconds(base->rig_s) + " at " + rate + " Hz) and " + Seconds(base->compute_s) + " of compute.\n";
  const auto titles = FactorTitles();
  for (const std::string& factor : factors) {
    const Row* best = nullptr;
    int count = 0;
    for (const Row& r : rows)
      if (r.factor == factor) {
        ++count;
        if (!best || r.exact > best->exact) best = &r;
      }
    if (!best || count < 2) continue;
    std::string line = "- **" + factor + "**: best " + best->value + " with " + Percent(best->exact) + " no error";
    if (base && !best->is_base) {
      line += " (" + Printed("%+.1f", 100 * (best->exact - base->exact)) + " points against the base";
      if (base->captures > 0 && best->captures != base->captures)
        line += ", " + Printed("%.2fx", static_cast<double>(best->captures) / base->captures) + " the captures";
      if (base->compute_s > 0 && factor != "column_window")
        line += ", " + Printed("%.2fx", best->compute_s / base->compute_s) + " the compute";
      if (base->decode_s > 0 && factor == "column_window")
        line += ", " + Printed("%.2fx", best->decode_s / base->decode_s) + " the decode time";
      line += ")";
    } else if (best->is_base) {
      line += " (the base itself)";
    }
    md += line + ".\n";
  }
  // The iteration curve and the base share their first iterations: a check.
  for (const Row& r : rows)
    if (base && r.factor == "iterations" && r.iterations == base->iterations && !r.is_base) {
      md += "- Check: the long session's checkpoint at iteration " + std::to_string(r.iterations) + " scores " +
            Percent(r.exact) + " against the base session's " + Percent(base->exact) +
            (r.exact == base->exact && r.captures == base->captures
                 ? ": identical, as it must be (same spec and seed; only the total iterations differ)"
                 : ": they differ, though the first iterations of two sessions with the same seed should agree") +
            ". Their compute times (the same work) were " + Seconds(r.compute_s) + " and " + Seconds(base->compute_s) +
            ": the spread of this machine's time measurements.\n";
    }
  for (const Row& r : rows)
    if (!r.warning.empty()) md += "- `" + r.id + "`: the daemon warned: " + r.warning + "\n";
  md += "\n";

  // The ladder: each step against the one it builds on (the previous step,
  // or step M for a value "N (M) ...": an alternative on top of M).
  {
    std::vector<const Row*> steps;
    for (const Row& r : rows)
      if (r.factor == "ladder") steps.push_back(&r);
    if (steps.size() >= 2) {
      md += "### What each change bought\n\n";
      md += "Each step of the `ladder` table against the step it builds on (`N (M)`: on top of step M instead of "
            "step N - 1), same seed and iterations:\n\n";
      for (std::size_t i = 1; i < steps.size(); ++i) {
        const Row* previous = steps[i - 1];
        const std::string& value = steps[i]->value;
        const auto open = value.find(" ("), close = value.find(')');
        if (open != std::string::npos && close != std::string::npos && close > open + 2) {
          const std::string on = value.substr(open + 2, close - open - 2);
          for (const Row* candidate : steps)
            if (candidate->value.rfind(on + " ", 0) == 0) previous = candidate;
        }
        md += "- " + value + ": " + Printed("%+.1f", 100 * (steps[i]->exact - previous->exact)) +
              " points no error (" + Percent(steps[i]->exact) + " against " + Percent(previous->exact) + "), " +
              std::to_string(steps[i]->captures) + " captures against " + std::to_string(previous->captures) +
              (previous->compute_s > 0 ? ", " + Printed("%.2fx", steps[i]->compute_s / previous->compute_s) + " the compute"
                                       : std::string()) +
              (steps[i]->has_contrast ? "; patterns " + ContrastText(*steps[i]) : std::string()) +
              (steps[i]->state_reason.rfind("converged", 0) == 0 ? "; " + steps[i]->state_reason : std::string()) + ".\n";
      }
      md += "\n";
    }
  }

  if (families.size() >= 2) {
    md += "## The fronts, old and new\n\n";
    md += "![Pareto fronts on captures](" + link + "/fronts_vs_captures.png)\n\n";
    md += "The best pixels-with-no-error of each schedule family within a capture budget (any of its points, "
          "checkpoints included), and the difference against the first family:\n\n";
    std::vector<std::vector<std::string>> table = {{"at most"}};
    for (const std::string& f : families) table[0].push_back(f);
    table[0].push_back(families.back() + " - " + families.front());
    for (long long budget : {1000LL, 2000LL, 4000LL, 7000LL}) {
      std::vector<std::string> line = {std::to_string(budget) + " captures"};
      std::optional<Row> first, last;
      for (std::size_t f = 0; f < families.size(); ++f) {
        const std::vector<Row> members = RowsOf(rows, families[f]);
        const Row* best = BestWithin(members, budget);
        if (best && f == 0) first = *best;
        if (best && f + 1 == families.size()) last = *best;
        line.push_back(best ? Percent(best->exact) + " (`" + best->id + "`, " + std::to_string(best->captures) + ")" : "none");
      }
      line.push_back(first && last ? Printed("%+.1f points", 100 * (last->exact - first->exact)) : "");
      table.push_back(line);
    }
    md += RenderMarkdownTable(table) + "\n";
  }

  md += "## Accuracy against cost\n\n";
  md += "![accuracy against captures](" + link + "/accuracy_vs_captures.png)\n\n";
  md += "![accuracy against time](" + link + "/accuracy_vs_time.png)\n\n";
  md += "### The Pareto front\n\n";
  md += "The settings no other setting beats on both tuning time (rig time at " + rate +
        " Hz + compute) and pixels with no error, cheapest first:\n\n";
  {
    std::vector<std::vector<std::string>> table = {
        {"point", "no error", "within 1", "mean error", "captures", "rig time", "compute", "tuning time"}};
    for (int i : ParetoFront(rows, TimeCost)) {
      const Row& r = rows[static_cast<std::size_t>(i)];
      table.push_back({"`" + r.id + "`" + (r.is_base ? " (base)" : ""), Percent(r.exact), Percent(r.within1),
                       Printed("%.2f", r.mean_error), std::to_string(r.captures), Seconds(r.rig_s), Seconds(r.compute_s),
                       Seconds(r.time_s())});
    }
    md += RenderMarkdownTable(table) + "\n";
  }
  md += "On captures alone (the cost on a real rig, where capture dominates), the front is:";
  for (int i : ParetoFront(rows, CapturesCost)) md += " `" + rows[static_cast<std::size_t>(i)].id + "`";
  md += ".\n\n";

  md += "## One factor at a time\n\n";
  md += "![accuracy per factor](" + link + "/factors.png)\n\n";
  for (const std::string& factor : factors) {
    const auto title = titles.count(factor) ? titles.at(factor) : factor;
    md += "### " + title + "\n\n";
    if (factor == "iterations") md += "![accuracy against iterations](" + link + "/iterations.png)\n\n";
    if (factor == "column_window")
      md += "The same trained patterns and decoder, decoded with the search restricted to projector columns "
            "[lo, hi] (`DecodeOptions.min_column`/`max_column`) instead of all N: pixels whose true column lies "
            "outside the window cannot be right. Training costs are the base session's.\n\n";
    const bool has_zero = std::any_of(rows.begin(), rows.end(),
                                      [&](const Row& r) { return r.factor == factor && r.iterations == 0; });
    if (factor == "iterations" && has_zero)
      md += "0 iterations are the initial patterns (a session of 0 iterations with the same seed, U[0.45, 0.55] "
            "band-limited); the others are checkpoints of one session, so their costs are cumulative.\n\n";
    std::vector<std::vector<std::string>> table = {kHeader};
    table[0][6] = "rig time @ " + rate + " Hz";
    for (const Row& r : rows)
      if (r.factor == factor) table.push_back(TableRow(r));
    if (table.size() == 1)
      md += "No results for this factor (see the missing points above).\n\n";
    else
      md += RenderMarkdownTable(table) + "\n";
  }
  md += "## Files\n\n";
  md += "- `" + link + "/results.json`: every point's metrics, costs (with the phase times), session id, resolved "
        "spec and slice, and the plan (`sltune sweep merge` output).\n";
  md += "- `" + link + "/accuracy_vs_captures.png`, `accuracy_vs_time.png`, `iterations.png`, `factors.png`.\n";
  WriteFile(doc, md);
  written.push_back(doc);
  return written;
}

}  // namespace sltune::client::sweep
