// Text rendering for the terminal: the progress bar and the loss plot of
// `sltune watch`, durations, and tables. Pure functions of their inputs, so the
// tests compare exact strings; the caller decides whether to redraw in place.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "sltune/report/markdown.h"

namespace sltune::client {

// "42s", "3m05s", "1h02m", "3d04h"; "--" when unknown (<= 0 or not finite).
std::string FormatDuration(double seconds);

// Unicode block bar of exactly `width` cells (eighths of a cell with U+2589..
// U+258F), for done/total in [0, 1]: "█████▌    ".
std::string RenderBar(double fraction, int width);

struct ProgressLine {
  int iteration = 0;  // iterations done
  int total = 0;      // iterations in all (0 unknown)
  double loss = 0.0;
  bool has_loss = false;
  double eta_s = 0.0;  // 0 unknown
};
// "[█████▌    ]  120/300  40.0%  loss 0.1234  ETA 1m05s", the bar `bar_width` cells.
std::string RenderProgress(const ProgressLine& progress, int bar_width);

// A line chart of `values` (oldest first) in unicode braille: `height` text
// rows of `width` cells, each cell 2 x 4 dots. Values are bucketed (mean) onto
// the 2 * width dot columns, or interpolated when there are fewer, and scaled
// between their min and max; consecutive points are joined vertically so the
// curve reads as a line. Rows have no
// labels; an empty input gives blank rows.
std::vector<std::string> RenderBrailleChart(const std::vector<double>& values, int width,
                                            int height);

// RenderBrailleChart framed with the y range and x range:
//   "    0.9123 ┤⠉⠑⠢⣀..."
//   "           │..."
//   "    0.1021 ┤...⣀⣀"
//   "           └ iterations 0 .. 299"
// first/last_iteration label the x axis.
std::vector<std::string> RenderLossPlot(const std::vector<double>& losses, int first_iteration,
                                        int last_iteration, int width, int height);

// A left-aligned text table, columns separated by two spaces, widths from
// the longest cell (in UTF-8 code points).
std::string RenderTable(const std::vector<std::vector<std::string>>& rows);

// Text from the daemon (names, reasons, errors, warnings) made safe to print:
// every control character a terminal would act on (C0 but tab and newline,
// DEL, C1) is
// written as a visible escape ("\x1b", "\u009b"), so a name or a rig's
// message cannot move the cursor, recolour or retitle the terminal. The
// tables, the watch view and the error lines all print through it.
std::string TerminalSafe(std::string_view text);

// Display width of UTF-8 text (code points; every character we print is one
// cell): sltune::report's, which its markdown tables are padded with.
using report::DisplayWidth;

// `text` as one line of at most `columns` (>= 1) code points, for a view redrawn
// in place (a line the terminal wraps breaks the redraw): TerminalSafe, tabs and
// newlines as spaces, and cut with "…" when longer. A code point is taken as one
// column (braille, box drawing, blocks); East Asian wide characters would count twice.
std::string FitToColumns(std::string_view text, int columns);

}  // namespace sltune::client
