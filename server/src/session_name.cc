#include "session_name.h"

#include <algorithm>
#include <cstdio>
#include <optional>
#include <string>

namespace sltune::server {

std::size_t CountCharacters(std::string_view utf8) {
  return static_cast<std::size_t>(std::count_if(utf8.begin(), utf8.end(), [](char c) {
    return (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  }));
}

namespace {

// The first control character of `utf8` (C0, DEL or C1: what a terminal acts
// on) as its code point and 1-based character position; nullopt when none.
struct ControlCharacter {
  unsigned code_point = 0;
  std::size_t position = 0;
};
std::optional<ControlCharacter> FirstControlCharacter(std::string_view utf8) {
  std::size_t position = 0;
  for (std::size_t i = 0; i < utf8.size(); ++i) {
    const auto byte = static_cast<unsigned char>(utf8[i]);
    if ((byte & 0xC0) == 0x80) continue;  // a continuation byte
    ++position;
    if (byte < 0x20 || byte == 0x7F) return ControlCharacter{byte, position};
    // C1 controls U+0080-U+009F are encoded C2 80 .. C2 9F.
    if (byte == 0xC2 && i + 1 < utf8.size()) {
      const auto next = static_cast<unsigned char>(utf8[i + 1]);
      if (next >= 0x80 && next <= 0x9F) return ControlCharacter{next, position};
    }
  }
  return std::nullopt;
}

}  // namespace

core::Status CheckSessionName(std::string_view name) {
  const std::size_t characters = CountCharacters(name);
  if (characters > kMaxSessionNameCharacters)
    return core::InvalidArgument("name: at most " + std::to_string(kMaxSessionNameCharacters) +
                                 " characters, got " + std::to_string(characters));
  if (const auto control = FirstControlCharacter(name)) {
    char code[16];
    std::snprintf(code, sizeof code, "U+%04X", control->code_point);
    return core::InvalidArgument("name: control characters (U+0000-U+001F, U+007F-U+009F) are not allowed, got " +
                                 std::string(code) + " at character " + std::to_string(control->position));
  }
  return core::Status::Ok();
}

}  // namespace sltune::server
