// sltuned's config file (JSON with comments). Properties: no crash; a refusal
// names the key; an accepted and checked config printed by --print-config
// (ConfigToJson) reads back to the same config.
#include <cstddef>
#include <cstdint>
#include <string>

#include "config.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sltune::server;
  const std::string text(reinterpret_cast<const char*>(data), size);
  ConfigEnvironment env;
  env.home = "/home/fuzz";
  const DaemonConfig base = DefaultConfig(env);
  auto config = ApplyConfigJson(text, "fuzz.json", base);
  if (!config.ok()) {
    sltune::fuzz::CheckMessage(config.status().message());
    return 0;
  }
  if (auto checked = config->Check(); !checked.ok()) {
    sltune::fuzz::CheckMessage(checked.message());
    return 0;
  }
  const std::string printed = ConfigToJson(*config);
  auto again = ApplyConfigJson(printed, "printed.json", base);
  if (!again.ok()) sltune::fuzz::Fail("--print-config output is refused", again.status().message());
  if (ConfigToJson(*again) != printed) sltune::fuzz::Fail("--print-config output reads back differently", printed);
  return 0;
}
