// ScreenRect, the X11 geometry text of a projector's monitor: parsed by every
// hardware rig spec, so it is compiled whether or not this build has the X11
// backend (SLTUNE_WITH_X11).
#include <cstdio>
#include <string>

#include "sltune/devices/hw/projector.h"

namespace sltune::devices::hw {

core::StatusOr<ScreenRect> ScreenRect::Parse(const std::string& text) {
  ScreenRect rect;
  char x_sign = '+', y_sign = '+';
  int consumed = 0;
  const int got = std::sscanf(text.c_str(), "%dx%d%c%d%c%d%n", &rect.width, &rect.height, &x_sign,
                              &rect.x, &y_sign, &rect.y, &consumed);
  if (got != 6 || consumed != static_cast<int>(text.size()) || x_sign != '+' || y_sign != '+' ||
      rect.width <= 0 || rect.height <= 0 || rect.x < 0 || rect.y < 0)
    return core::InvalidArgument(
        "screen '" + text +
        "' is not a monitor rectangle WIDTHxHEIGHT+X+Y (e.g. 1920x1080+1920+0)");
  return rect;
}

std::string ScreenRect::ToString() const {
  return std::to_string(width) + "x" + std::to_string(height) + "+" + std::to_string(x) + "+" +
         std::to_string(y);
}

}  // namespace sltune::devices::hw
