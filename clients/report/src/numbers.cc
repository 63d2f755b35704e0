#include "sltune/report/numbers.h"

#include <cmath>
#include <ctime>

namespace sltune::report {

std::string PrintedTime(std::int64_t unix_ms, const char* format, bool utc) {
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

std::string UtcDate(std::int64_t unix_ms) {
  return PrintedTime(unix_ms, "%Y-%m-%d %H:%M UTC", /*utc=*/true);
}

std::string Percent(double fraction) { return Printed("%.1f%%", 100 * fraction); }

std::string Seconds(double seconds) {
  if (!std::isfinite(seconds)) return "-";
  if (seconds < 1) return Printed("%.3f s", seconds);
  if (seconds < 120) return Printed("%.1f s", seconds);
  if (seconds < 7200) return Printed("%.1f min", seconds / 60);
  return Printed("%.2f h", seconds / 3600);
}

std::string JoinedWithAnd(const std::vector<std::string>& parts) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i)
    out += (i == 0 ? "" : i + 1 == parts.size() ? " and " : ", ") + parts[i];
  return out;
}

}  // namespace sltune::report
