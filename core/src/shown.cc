#include "sltune/core/shown.h"

namespace sltune::core {
namespace {

// Escapes control bytes of the first `max_bytes` of `value` into `out`;
// whether it was cut.
bool AppendEscapedPrefix(std::string_view value, std::size_t max_bytes, std::string* out) {
  static const char* hex = "0123456789abcdef";
  for (std::size_t i = 0; i < value.size() && i < max_bytes; ++i) {
    const auto c = static_cast<unsigned char>(value[i]);
    if (c < 0x20 || c == 0x7f) {
      *out += "\\x";
      *out += hex[c >> 4];
      *out += hex[c & 15];
    } else {
      *out += static_cast<char>(c);
    }
  }
  return value.size() > max_bytes;
}

std::string CutNote(std::string_view value) { return " (" + std::to_string(value.size()) + " bytes)"; }

}  // namespace

std::string Shown(std::string_view value, std::size_t max_bytes) {
  std::string shown = "\"";
  if (!AppendEscapedPrefix(value, max_bytes, &shown)) return shown + "\"";
  return shown + "...\"" + CutNote(value);
}

std::string ShownBare(std::string_view value, std::size_t max_bytes) {
  std::string shown;
  if (!AppendEscapedPrefix(value, max_bytes, &shown)) return shown;
  return shown + "..." + CutNote(value);
}

}  // namespace sltune::core
