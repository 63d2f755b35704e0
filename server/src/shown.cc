#include "shown.h"

namespace sltune::server {

std::string Shown(std::string_view value, std::size_t max_bytes) {
  static const char* hex = "0123456789abcdef";
  std::string shown = "\"";
  for (std::size_t i = 0; i < value.size() && i < max_bytes; ++i) {
    const auto c = static_cast<unsigned char>(value[i]);
    if (c < 0x20 || c == 0x7f) {
      shown += "\\x";
      shown += hex[c >> 4];
      shown += hex[c & 15];
    } else {
      shown += static_cast<char>(c);
    }
  }
  if (value.size() <= max_bytes) return shown + "\"";
  return shown + "...\" (" + std::to_string(value.size()) + " bytes)";
}

}  // namespace sltune::server
