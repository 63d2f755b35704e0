// printf-style text and times: the CLI's one number- and time-formatting
// helper (internal to the client library). At most 511 characters; longer
// output is cut there.
#pragma once

#include <cstdint>
#include <cstdio>
#include <ctime>
#include <string>

namespace sltune::client {

template <typename... Values>
std::string Printed(const char* format, Values... values) {
  char buffer[512];
  std::snprintf(buffer, sizeof buffer, format, values...);
  return buffer;
}

// A Unix time in milliseconds as strftime's `format` says, in local time or UTC.
inline std::string PrintedTime(std::int64_t unix_ms, const char* format, bool utc) {
  const std::time_t seconds = static_cast<std::time_t>(unix_ms / 1000);
  std::tm parts{};
  if (utc)
    gmtime_r(&seconds, &parts);
  else
    localtime_r(&seconds, &parts);
  char buffer[128];
  if (std::strftime(buffer, sizeof buffer, format, &parts) == 0) return "";
  return buffer;
}

}  // namespace sltune::client
