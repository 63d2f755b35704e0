// A number for a message: the shortest text that reads back as the same
// double ("0.3", "1e-06", "nan", "inf"), so a message shows exactly the value
// that was refused. Header-only and dependency-free: the clients, which link
// only the API, format limits with it too (limits.h).
#pragma once

#include <charconv>
#include <string>

namespace sltune::core {

inline std::string FormatNumber(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

}  // namespace sltune::core
