// printf-style text: the CLI's one number-formatting helper (internal to the
// client library). At most 511 characters; longer output is cut there.
#pragma once

#include <cstdio>
#include <string>

namespace sltune::client {

template <typename... Values>
std::string Printed(const char* format, Values... values) {
  char buffer[512];
  std::snprintf(buffer, sizeof buffer, format, values...);
  return buffer;
}

}  // namespace sltune::client
