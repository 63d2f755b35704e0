#include "sltune/core/json_input.h"

namespace sltune::core {

Status CheckJsonNesting(std::string_view text, bool comments, int max_depth) {
  int depth = 0;
  const std::size_t size = text.size();
  for (std::size_t i = 0; i < size; ++i) {
    const char c = text[i];
    if (c == '"') {  // a string: skip to its closing quote, past escapes
      for (++i; i < size && text[i] != '"'; ++i)
        if (text[i] == '\\') ++i;
    } else if (comments && c == '/' && i + 1 < size && text[i + 1] == '/') {
      while (i < size && text[i] != '\n') ++i;
    } else if (comments && c == '/' && i + 1 < size && text[i + 1] == '*') {
      const std::size_t end = text.find("*/", i + 2);
      i = end == std::string_view::npos ? size : end + 1;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) {
        // JsonSyntaxErrorAt's position is 1-based; its "not valid JSON" head fits too.
        return InvalidArgument(JsonSyntaxErrorAt(text, i + 1) + ": nested deeper than " +
                               std::to_string(max_depth) + " levels");
      }
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return Status::Ok();
}

}  // namespace sltune::core
