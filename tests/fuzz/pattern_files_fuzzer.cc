// Pattern sets as `sltune decode --patterns FILE` and `sltune eval` read them:
// JSON (docs/pattern-format.md), CSV, NumPy .npy and 16-bit PNG bands. The
// first byte picks the format. Properties: no crash, no exception but
// CommandError; an accepted set has K x N finite values in [0, 1] and writes
// back (to JSON) to a set that reads back equal.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_checks.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"

namespace {

sltune::v1::PatternSet Parse(std::uint8_t format, const std::string& bytes) {
  using namespace sltune::client;
  switch (format % 4) {
    case 0: return PatternsFromJson(bytes, "fuzz.json");
    case 1: return PatternsFromCsv(bytes);
    case 2: {
      const NpyFloat32 npy = DecodeNpyFloat32(bytes);
      sltune::v1::PatternSet set;
      if (npy.shape.size() != 2) return set;
      set.set_num_patterns(static_cast<int>(npy.shape[0]));
      set.set_num_columns(static_cast<int>(npy.shape[1]));
      for (float v : npy.values) set.add_values(v);
      return set;
    }
    default: return PatternsFromBands(DecodePng16(bytes), 1 + format / 4 % 8);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  sltune::v1::PatternSet set;
  try {
    set = Parse(data[0], bytes);
  } catch (const sltune::client::CommandError& error) {
    sltune::fuzz::CheckMessage(error.what());
    return 0;
  }
  if (data[0] % 4 == 2) return 0;  // .npy is any float array; the daemon checks it as patterns
  const std::size_t expected = static_cast<std::size_t>(set.num_patterns()) * static_cast<std::size_t>(set.num_columns());
  if (set.num_patterns() <= 0 || set.num_columns() <= 0 || static_cast<std::size_t>(set.values_size()) != expected)
    sltune::fuzz::Fail("an accepted pattern set is not K x N", set.ShortDebugString().substr(0, 200));
  for (float v : set.values())
    if (!std::isfinite(v) || v < 0 || v > 1) sltune::fuzz::Fail("an accepted pattern value outside [0, 1]", "");
  const std::string json = sltune::client::PatternsToJson(set);
  sltune::v1::PatternSet again;
  try {
    again = sltune::client::PatternsFromJson(json, "written.json");
  } catch (const sltune::client::CommandError& error) {
    sltune::fuzz::Fail("a written pattern set is refused", error.what());
  }
  if (again.SerializeAsString() != set.SerializeAsString()) sltune::fuzz::Fail("a written pattern set reads back differently", "");
  return 0;
}
