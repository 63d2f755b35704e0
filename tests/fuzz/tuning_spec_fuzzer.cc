// A tuning spec as `sltune start --spec FILE` reads it (protobuf JSON), then
// as the daemon takes it: ResolveSpec, fitted to a rig's shape, its penalty
// made. Properties: no crash; a refusal names what is wrong; an accepted spec
// written back with every field set resolves to the same spec again.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_checks.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/spec.h"
#include "spec_convert.h"

namespace {

void CheckResolved(const sltune::v1::TuningSpec& spec) {
  auto fitted = sltune::server::ResolveStoredSpec(spec, "sim:board", 608, 160, 120);
  if (!fitted.ok()) {
    sltune::fuzz::CheckMessage(fitted.status().message());
    return;
  }
  auto penalty = sltune::core::MakeSessionPenalty(fitted->spec);
  if (!penalty.ok()) sltune::fuzz::Fail("a fitted spec whose penalty cannot be made", penalty.status().message());
  const sltune::v1::TuningSpec full = sltune::server::ToProto(fitted->spec);
  auto again = sltune::server::ResolveSpec(full);
  if (!again.ok()) sltune::fuzz::Fail("a resolved spec written back is refused", again.status().message());
  std::string a, b;
  full.SerializeToString(&a);
  sltune::server::ToProto(*again).SerializeToString(&b);
  if (a != b) sltune::fuzz::Fail("a resolved spec written back resolves differently", full.ShortDebugString());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  sltune::v1::TuningSpec spec;
  try {
    sltune::client::FromJson(text, "fuzz.json", &spec);
  } catch (const sltune::client::CommandError& error) {
    sltune::fuzz::CheckMessage(error.what());
    return 0;
  }
  CheckResolved(spec);
  return 0;
}
