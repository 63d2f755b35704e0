// GenicamOptions: what a genicam: rig spec sets, checked in every build
// (with or without the Aravis backend), so that specs parse the same.
#include <cmath>
#include <string>

#include "sltune/core/format_number.h"
#include "sltune/devices/hw/camera.h"

namespace sltune::devices::hw {

core::Status GenicamOptions::Check() const {
  auto range = [](const char* field, double value, double lo, double hi) -> core::Status {
    if (!(value >= lo && value <= hi))
      return core::InvalidArgument(std::string(field) + " " + core::FormatNumber(value) + " is outside [" +
                                   core::FormatNumber(lo) + ", " + core::FormatNumber(hi) + "]");
    return core::Status::Ok();
  };
  if (trigger == Trigger::kHardware && trigger_line.empty())
    return core::InvalidArgument("trigger: hardware needs a line (trigger=hardware:Line1)");
  if (packet_size != 0) SLTUNE_RETURN_IF_ERROR(range("packet_size", packet_size, 576, 16384));
  SLTUNE_RETURN_IF_ERROR(range("frame_timeout", frame_timeout_ms, 10, 60000));
  SLTUNE_RETURN_IF_ERROR(range("max_discards", max_discards, 0, 100));
  SLTUNE_RETURN_IF_ERROR(range("reconnect", reconnect_s, 0, 3600));
  if (gain && !std::isfinite(*gain)) return core::InvalidArgument("gain must be a finite number");
  if (black_level && !std::isfinite(*black_level)) return core::InvalidArgument("black_level must be a finite number");
  return core::Status::Ok();
}

std::string GenicamTriggerName(const GenicamOptions& options) {
  switch (options.trigger) {
    case GenicamOptions::Trigger::kSoftware: return "software";
    case GenicamOptions::Trigger::kHardware: return "hardware:" + options.trigger_line;
    case GenicamOptions::Trigger::kFree: return "free";
  }
  return "?";
}

}  // namespace sltune::devices::hw
