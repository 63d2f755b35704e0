// Scene JSON (sim:FILE inside the daemon's scene_dirs): every input is refused
// or parsed without a crash, and a refusal never quotes the bytes it read.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz/fuzz_checks.h"
#include "sltune/devices/sim/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  // No base dir: a mesh path resolves nowhere the harness could read.
  auto scene = sltune::devices::sim::ParseScene(text, "fuzz.json", "/nonexistent");
  if (!scene.ok()) sltune::fuzz::CheckMessage(scene.status().message());
  return 0;
}
