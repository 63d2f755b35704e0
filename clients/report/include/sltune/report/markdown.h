// Markdown tables, aligned for reading as plain text too.
#pragma once

#include <string>
#include <vector>

namespace sltune::report {

// The first row is the header; columns are padded to their widest cell
// (counting UTF-8 code points), rows may be shorter than the header.
std::string MarkdownTable(const std::vector<std::vector<std::string>>& rows);
// Width of `text` in code points (UTF-8 lead bytes).
int DisplayWidth(const std::string& text);

}  // namespace sltune::report
