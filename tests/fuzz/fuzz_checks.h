// What every harness checks of a refusal besides "no crash": the message is
// bounded and names a field (never empty).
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
}

}  // namespace sltune::fuzz
