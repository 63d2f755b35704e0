#include "sltune/core/range_check.h"

#include <string>

namespace sltune::core {

Status CheckInRange(std::string_view field, long long value, const IntRange& range) {
  if (range.Contains(value)) return Status::Ok();
  return InvalidArgument(std::string(field) + " must be in " + range.Text() + ", got " + std::to_string(value));
}

Status CheckInRange(std::string_view field, double value, const RealRange& range) {
  if (range.Contains(value)) return Status::Ok();
  return InvalidArgument(std::string(field) + " must be in " + range.Text() + ", got " + FormatNumber(value));
}

}  // namespace sltune::core
