#include "sltune/core/shown.h"

namespace sltune::core {
namespace {

// The length of the well-formed UTF-8 sequence that starts `value` at `i`
// (2 to 4 bytes, no overlong form, no surrogate, at most U+10FFFF), or 0.
std::size_t Utf8SequenceAt(std::string_view value, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(value[i + k]); };
  const auto c = byte(0);
  std::size_t length = 0;
  unsigned low = 0x80, high = 0xBF;  // the allowed range of the second byte
  if (c >= 0xC2 && c <= 0xDF) {
    length = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    length = 3;
    if (c == 0xE0) low = 0xA0;
    if (c == 0xED) high = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    length = 4;
    if (c == 0xF0) low = 0x90;
    if (c == 0xF4) high = 0x8F;
  } else {
    return 0;
  }
  if (i + length > value.size() || byte(1) < low || byte(1) > high) return 0;
  for (std::size_t k = 2; k < length; ++k)
    if (byte(k) < 0x80 || byte(k) > 0xBF) return 0;
  return length;
}

void AppendHex(const char* prefix, unsigned c, std::string* out) {
  static const char* hex = "0123456789abcdef";
  *out += prefix;
  *out += hex[(c >> 4) & 15];
  *out += hex[c & 15];
}

// Escapes the first `max_bytes` of `value` into `out`; whether it was cut.
// What a terminal could take as a command is escaped: C0 and DEL as \xNN,
// C1 (U+0080-U+009F, which some terminals obey like ESC) as \u00NN, and
// bytes that are not well-formed UTF-8 (a lone 0x9b is CSI to an 8-bit
// terminal) as \xNN. A UTF-8 character is never cut in two.
bool AppendEscapedPrefix(std::string_view value, std::size_t max_bytes, std::string* out) {
  std::size_t i = 0;
  while (i < value.size() && i < max_bytes) {
    const auto c = static_cast<unsigned char>(value[i]);
    if (c < 0x80) {
      if (c < 0x20 || c == 0x7f) {
        AppendHex("\\x", c, out);
      } else {
        *out += static_cast<char>(c);
      }
      ++i;
      continue;
    }
    const std::size_t length = Utf8SequenceAt(value, i);
    if (length == 0) {
      AppendHex("\\x", c, out);
      ++i;
    } else if (i + length > max_bytes) {
      break;
    } else if (c == 0xC2 && static_cast<unsigned char>(value[i + 1]) < 0xA0) {
      AppendHex("\\u00", static_cast<unsigned char>(value[i + 1]), out);
      i += length;
    } else {
      out->append(value.substr(i, length));
      i += length;
    }
  }
  return i < value.size();
}

std::string CutNote(std::string_view value) {
  return " (" + std::to_string(value.size()) + " bytes)";
}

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
