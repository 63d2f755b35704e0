#include "sltune/report/markdown.h"

#include <algorithm>

namespace sltune::report {

int DisplayWidth(const std::string& text) {
  int width = 0;
  for (unsigned char c : text)
    if ((c & 0xC0) != 0x80) ++width;  // count lead bytes, not continuation bytes
  return width;
}

std::string MarkdownTable(const std::vector<std::vector<std::string>>& rows) {
  std::vector<int> widths;
  for (const auto& row : rows)
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (widths.size() <= c) widths.push_back(3);  // room for the "---" rule
      widths[c] = std::max(widths[c], DisplayWidth(row[c]));
    }
  auto line = [&](const std::vector<std::string>& row) {
    std::string out = "|";
    for (std::size_t c = 0; c < widths.size(); ++c) {
      const std::string cell = c < row.size() ? row[c] : "";
      out += ' ';
      out += cell;
      out += std::string(static_cast<std::size_t>(widths[c] - DisplayWidth(cell) + 1), ' ');
      out += '|';
    }
    return out + "\n";
  };
  std::string out;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    out += line(rows[r]);
    if (r == 0) {
      std::vector<std::string> rule;
      for (int width : widths) rule.push_back(std::string(static_cast<std::size_t>(width), '-'));
      out += line(rule);
    }
  }
  return out;
}

}  // namespace sltune::report
