// Checkpoint ids (CheckpointInfo.checkpoint_id): "c-" and the iteration in
// eight digits. Header-only, like limits.h: the daemon names its checkpoint
// files with it and the clients turn `--from SESSION:300` into an id with it.
#pragma once

#include <charconv>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

namespace sltune::core {

// "c-00000050" for iteration 50.
inline std::string CheckpointId(int iteration) {
  char text[32];
  std::snprintf(text, sizeof text, "c-%08d", iteration);
  return text;
}

// The iteration of "c-IIIIIIII", or nullopt when `id` is not of that form.
inline std::optional<int> ParseCheckpointId(std::string_view id) {
  if (id.size() != 10 || !id.starts_with("c-")) return std::nullopt;
  int iteration = 0;
  const char* end = id.data() + id.size();
  auto [ptr, ec] = std::from_chars(id.data() + 2, end, iteration);
  if (ec != std::errc() || ptr != end || iteration < 0) return std::nullopt;
  return iteration;
}

}  // namespace sltune::core
