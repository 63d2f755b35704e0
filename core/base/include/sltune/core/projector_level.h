// The one rule for a pattern value on a projector of `bits` bits: the value
// clamped to [0, 1] (NaN as 0) and rounded to the nearest of 2^bits levels.
// The X11 projector shows values by it, and `sltune patterns get --format
// frames` writes the frames another player shows by it.
#pragma once

#include <algorithm>
#include <cmath>

namespace sltune::core {

// bits in [1, 16].
inline unsigned ProjectorLevel(float value, int bits) {
  const float v = std::clamp(std::isnan(value) ? 0.0f : value, 0.0f, 1.0f);
  const unsigned levels = (1u << bits) - 1u;
  return static_cast<unsigned>(std::lround(v * static_cast<float>(levels)));
}

}  // namespace sltune::core
