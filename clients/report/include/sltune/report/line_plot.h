// A line plot of named series on one pair of axes, with a legend: what the
// doc generators (fig9) draw their curves with.
#pragma once

#include <string>
#include <vector>

namespace sltune::report {

struct Series {
  std::string name;
  std::vector<double> x, y;
};

struct LinePlot {
  std::string title;
  std::string x_label, y_label;  // with their units, e.g. "iteration", "pixels with no error (%)"
  bool log_y = false;
  std::vector<Series> series;
};

// The plot as PNG bytes (900 x 500). Series i is drawn in SeriesColour(i); a
// series of one point is a dot. With no points at all, the picture says so.
std::string LinePlotPng(const LinePlot& plot);

}  // namespace sltune::report
