// Numbers and times as the reports print them.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace sltune::report {

// printf-style text, at most 511 characters (longer output is cut there).
template <typename... Values>
std::string Printed(const char* format, Values... values) {
  char buffer[512];
  std::snprintf(buffer, sizeof buffer, format, values...);
  return buffer;
}

// A Unix time in milliseconds as strftime's `format` says, in local time or UTC.
std::string PrintedTime(std::int64_t unix_ms, const char* format, bool utc);
// "2026-12-24 19:30 UTC"
std::string UtcDate(std::int64_t unix_ms);
// 0.925 -> "92.5%"
std::string Percent(double fraction);
// "0.123 s", "12.3 s", "4.5 min", "2.10 h"; "-" when not finite.
std::string Seconds(double seconds);
// "a", "a and b", "a, b and c"
std::string JoinedWithAnd(const std::vector<std::string>& parts);

}  // namespace sltune::report
