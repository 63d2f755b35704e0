#include "sltune/client/terminal.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "printed.h"

namespace sltune::client {
namespace {

// UTF-8 of a code point in U+0800 .. U+FFFF (every glyph used here).
std::string Utf8(char32_t code_point) {
  std::string out;
  out += static_cast<char>(0xE0 | (code_point >> 12));
  out += static_cast<char>(0x80 | ((code_point >> 6) & 0x3F));
  out += static_cast<char>(0x80 | (code_point & 0x3F));
  return out;
}

// A loss label of fixed width: 4 significant digits.
std::string AxisLabel(double value) { return Printed("%10.4g", value); }

}  // namespace

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds <= 0) return "--";
  const long long s = std::llround(seconds);
  char buffer[32];
  if (s < 60) {
    std::snprintf(buffer, sizeof buffer, "%llds", s);
  } else if (s < 3600) {
    std::snprintf(buffer, sizeof buffer, "%lldm%02llds", s / 60, s % 60);
  } else if (s < 86400) {
    std::snprintf(buffer, sizeof buffer, "%lldh%02lldm", s / 3600, (s % 3600) / 60);
  } else {
    std::snprintf(buffer, sizeof buffer, "%lldd%02lldh", s / 86400, (s % 86400) / 3600);
  }
  return buffer;
}

std::string RenderBar(double fraction, int width) {
  if (!std::isfinite(fraction)) fraction = 0;
  fraction = std::clamp(fraction, 0.0, 1.0);
  const long eighths = std::lround(fraction * width * 8);
  std::string out;
  for (int cell = 0; cell < width; ++cell) {
    const long filled = std::clamp(eighths - 8L * cell, 0L, 8L);
    if (filled == 8) {
      out += Utf8(0x2588);  // full block
    } else if (filled == 0) {
      out += ' ';
    } else {
      out += Utf8(static_cast<char32_t>(0x2590 - filled));  // U+258F is 1/8 ... U+2589 is 7/8
    }
  }
  return out;
}

std::string RenderProgress(const ProgressLine& progress, int bar_width) {
  const double fraction =
      progress.total > 0 ? static_cast<double>(progress.iteration) / progress.total : 0.0;
  std::string out = "[";
  out += RenderBar(fraction, bar_width);
  out += "]";
  char buffer[128];
  if (progress.total > 0) {
    std::snprintf(buffer, sizeof buffer, "  %d/%d  %5.1f%%", progress.iteration, progress.total,
                  100.0 * fraction);
  } else {
    std::snprintf(buffer, sizeof buffer, "  %d", progress.iteration);
  }
  out += buffer;
  if (progress.has_loss) out += Printed("  loss %.4f", progress.loss);
  out += "  ETA ";
  out += FormatDuration(progress.eta_s);
  return out;
}

std::vector<std::string> RenderBrailleChart(const std::vector<double>& values, int width,
                                            int height) {
  width = std::max(width, 1);
  height = std::max(height, 1);
  const int dot_columns = 2 * width, dot_rows = 4 * height;
  std::vector<std::vector<std::uint8_t>> cells(
      static_cast<std::size_t>(height),
      std::vector<std::uint8_t>(static_cast<std::size_t>(width), 0));
  // One point per dot column, so the curve always spans the full width: the
  // mean of its bucket of values when there are more values than dot columns,
  // else the values linearly interpolated.
  std::vector<double> points;
  const std::size_t n = values.size(), columns = static_cast<std::size_t>(dot_columns);
  if (n >= columns) {
    for (std::size_t i = 0; i < columns; ++i) {
      const std::size_t begin = i * n / columns, end = std::max(begin + 1, (i + 1) * n / columns);
      double sum = 0;
      std::size_t count = 0;
      for (std::size_t j = begin; j < end; ++j)
        if (std::isfinite(values[j])) sum += values[j], ++count;
      points.push_back(count ? sum / static_cast<double>(count) : NAN);
    }
  } else if (n > 0) {
    for (std::size_t i = 0; i < columns; ++i) {
      const double at = n == 1 ? 0.0
                               : static_cast<double>(i) * static_cast<double>(n - 1) /
                                     static_cast<double>(columns - 1);
      const std::size_t left = std::min(static_cast<std::size_t>(at), n - 1),
                        right = std::min(left + 1, n - 1);
      const double t = at - static_cast<double>(left);
      points.push_back(values[left] + t * (values[right] - values[left]));
    }
  }
  double lo = INFINITY, hi = -INFINITY;
  for (double p : points)
    if (std::isfinite(p)) lo = std::min(lo, p), hi = std::max(hi, p);
  // Dot bits of a braille cell by (column, row) within it, U+2800 + bits.
  static constexpr std::uint8_t kDot[2][4] = {{0x01, 0x02, 0x04, 0x40}, {0x08, 0x10, 0x20, 0x80}};
  auto set_dot = [&](int x, int y) {
    cells[static_cast<std::size_t>(y / 4)][static_cast<std::size_t>(x / 2)] |= kDot[x % 2][y % 4];
  };
  int previous_row = -1;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!std::isfinite(points[i])) {
      previous_row = -1;
      continue;
    }
    // Row 0 is the top (the largest value); equal values sit mid-height.
    const double t = hi > lo ? (hi - points[i]) / (hi - lo) : 0.5;
    const int row = static_cast<int>(std::lround(t * (dot_rows - 1)));
    const int x = static_cast<int>(i);
    if (previous_row < 0) {
      set_dot(x, row);
    } else {
      // Join to the previous point: fill this column from just past the previous row.
      const int step = row > previous_row ? 1 : -1;
      for (int y = previous_row == row ? row : previous_row + step;; y += step) {
        set_dot(x, y);
        if (y == row) break;
      }
    }
    previous_row = row;
  }
  std::vector<std::string> lines;
  for (const auto& cell_row : cells) {
    std::string line;
    for (std::uint8_t bits : cell_row) line += Utf8(static_cast<char32_t>(0x2800 + bits));
    lines.push_back(std::move(line));
  }
  return lines;
}

std::vector<std::string> RenderLossPlot(const std::vector<double>& losses, int first_iteration,
                                        int last_iteration, int width, int height) {
  std::vector<std::string> chart = RenderBrailleChart(losses, width, height);
  double lo = INFINITY, hi = -INFINITY;
  for (double v : losses)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  const std::string blank(10, ' ');
  const bool has_range = lo <= hi;
  std::vector<std::string> lines;
  for (std::size_t r = 0; r < chart.size(); ++r) {
    std::string label = blank;
    std::string tick = Utf8(0x2502);                                      // │
    if (has_range && r == 0) label = AxisLabel(hi), tick = Utf8(0x2524);  // ┤
    if (has_range && r + 1 == chart.size() && r != 0) label = AxisLabel(lo), tick = Utf8(0x2524);
    label += ' ';
    label += tick;
    label += chart[r];
    lines.push_back(std::move(label));
  }
  std::string axis = blank;
  axis += ' ';
  axis += Utf8(0x2514);  // └
  axis += " iterations";
  if (!losses.empty()) {
    axis += ' ';
    axis += std::to_string(first_iteration);
    axis += " .. ";
    axis += std::to_string(last_iteration);
  }
  lines.push_back(axis);
  return lines;
}

std::string FitToColumns(std::string_view text, int columns) {
  std::string safe = TerminalSafe(text);
  std::replace_if(
      safe.begin(), safe.end(), [](char c) { return c == '\t' || c == '\n'; }, ' ');
  columns = std::max(columns, 1);
  if (DisplayWidth(safe) <= columns) return safe;
  // Keep columns - 1 code points, then the ellipsis.
  std::size_t end = 0;
  for (int kept = 0; end < safe.size(); ++end) {
    if ((static_cast<unsigned char>(safe[end]) & 0xC0) != 0x80 && kept++ == columns - 1) break;
  }
  return safe.substr(0, end) + Utf8(0x2026);  // …
}

std::string RenderTable(const std::vector<std::vector<std::string>>& unsafe_rows) {
  std::vector<std::vector<std::string>> rows;
  rows.reserve(unsafe_rows.size());
  for (const auto& row : unsafe_rows) {
    rows.emplace_back();
    for (const std::string& cell : row) rows.back().push_back(TerminalSafe(cell));
  }
  std::vector<int> widths;
  for (const auto& row : rows)
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (widths.size() <= c) widths.push_back(0);
      widths[c] = std::max(widths[c], DisplayWidth(row[c]));
    }
  std::string out;
  for (const auto& row : rows) {
    std::string line;
    for (std::size_t c = 0; c < row.size(); ++c) {
      line += row[c];
      if (c + 1 < row.size())
        line += std::string(static_cast<std::size_t>(widths[c] - DisplayWidth(row[c]) + 2), ' ');
    }
    out += line + "\n";
  }
  return out;
}

std::string TerminalSafe(std::string_view text) {
  static const char* hex = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto byte = static_cast<unsigned char>(text[i]);
    if ((byte < 0x20 && byte != '\t' && byte != '\n') || byte == 0x7F) {
      out += "\\x";
      out += hex[byte >> 4];
      out += hex[byte & 15];
    } else if (byte == 0xC2 && i + 1 < text.size() &&
               static_cast<unsigned char>(text[i + 1]) >= 0x80 &&
               static_cast<unsigned char>(text[i + 1]) <= 0x9F) {
      const auto code = static_cast<unsigned char>(text[++i]);  // C1: U+0080-U+009F
      out += "\\u00";
      out += hex[code >> 4];
      out += hex[code & 15];
    } else {
      out += static_cast<char>(byte);
    }
  }
  return out;
}

}  // namespace sltune::client
