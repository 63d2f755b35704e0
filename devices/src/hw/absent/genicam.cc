// The GenICam backend of a build configured without it (SLTUNE_WITH_GENICAM
// OFF, or libaravis-dev not found): the same functions, each a clear error,
// so that "genicam:..." rig specs still parse and name what is missing.
#include <memory>
#include <string>
#include <vector>

#include "sltune/devices/hw/camera.h"

namespace sltune::devices::hw {

namespace {

core::Status GenicamIsOff() {
  return core::FailedPrecondition(
      "genicam: this build has no GenICam backend (configured with SLTUNE_WITH_GENICAM=OFF; install "
      "libaravis-dev and configure with -DSLTUNE_WITH_GENICAM=ON)");
}

}  // namespace

core::StatusOr<std::vector<GenicamDeviceInfo>> ListGenicamCameras() { return GenicamIsOff(); }

core::StatusOr<std::unique_ptr<Camera>> OpenGenicamCamera(const std::string& /*id*/,
                                                          const GenicamOptions& /*options*/) {
  return GenicamIsOff();
}

}  // namespace sltune::devices::hw
