// Penalty specs ("tol:2", "huber:1.5", ...) and penalty-table JSON. Properties:
// no crash; every accepted penalty evaluates to a finite value at any offset,
// >= 0 except in a table (whose values may be negative, |value| <=
// kMaxPenaltyTableValue), through operator() and Fill alike; its ToString()
// parses back to the same values.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "fuzz/fuzz_checks.h"
#include "sltune/core/penalty.h"

namespace {

using sltune::core::Penalty;

bool InDomain(const Penalty& penalty, double v) {
  if (penalty.kind() == sltune::core::PenaltyKind::kTable)
    return std::abs(v) <= sltune::core::kMaxPenaltyTableValue;  // false for NaN
  return std::isfinite(v) && v >= 0;
}

void CheckValues(const Penalty& penalty) {
  const double probes[] = {0, 0.25, -0.5, 1, -1, 2.5, 7, -13, 100, 1e4, -1e4, 1e9};
  for (double x : probes)
    if (!InDomain(penalty, penalty(x))) sltune::fuzz::Fail("a penalty value outside its domain", penalty.ToString());
  std::vector<float> row(64);
  penalty.Fill(3.25f, -20, static_cast<int>(row.size()), row.data());
  for (float v : row)
    if (!InDomain(penalty, v)) sltune::fuzz::Fail("a filled penalty value outside its domain", penalty.ToString());
}

void CheckRoundTrip(const Penalty& penalty) {
  const std::string text = penalty.ToString();
  if (text.rfind("table", 0) == 0) return;  // a table's text names it, not its values
  auto again = sltune::core::ParsePenalty(text);
  if (!again.ok()) sltune::fuzz::Fail("ToString() does not parse back", text);
  for (double x : {0.0, 0.5, 1.0, 3.0, -4.0, 50.0})
    if ((*again)(x) != penalty(x)) sltune::fuzz::Fail("ToString() parses back to other values", text);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // The first byte picks the parser, so that one corpus serves both.
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  auto penalty = (data[0] & 1) ? sltune::core::ParsePenaltyTable(text, "fuzz.json") : sltune::core::ParsePenalty(text);
  if (!penalty.ok()) {
    sltune::fuzz::CheckMessage(penalty.status().message());
    return 0;
  }
  CheckValues(*penalty);
  CheckRoundTrip(*penalty);
  return 0;
}
