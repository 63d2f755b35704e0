// What every harness checks of a refusal besides "no crash": the message is
// bounded, names a field (never empty) and is safe on a terminal: no C0
// byte, DEL or C1 (U+0080-U+009F in UTF-8), whatever the input held
// (core::Shown escapes them; issue 27).
#pragma once

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string_view>

namespace sltune::fuzz {

// Longest message a parser may produce for any input (the daemon cuts what it
// sends at 1 KiB; a parser that echoes its input grows with it).
inline constexpr std::size_t kMaxMessageBytes = 4096;

inline void Fail(const char* what, std::string_view detail) {
  std::fprintf(stderr, "fuzz check failed: %s: %.*s\n", what, static_cast<int>(std::min<std::size_t>(detail.size(), 300)),
               detail.data());
  std::abort();
}

inline void CheckMessage(std::string_view message) {
  if (message.empty()) Fail("an error without a message", message);
  if (message.size() > kMaxMessageBytes) Fail("an error message longer than 4 KiB", message);
  for (std::size_t i = 0; i < message.size(); ++i) {
    const auto c = static_cast<unsigned char>(message[i]);
    const bool c1 = c == 0xc2 && i + 1 < message.size() && static_cast<unsigned char>(message[i + 1]) < 0xa0;
    if (c < 0x20 || c == 0x7f || c1) Fail("a control character in an error message", message);
  }
}

}  // namespace sltune::fuzz
