// The libcamera backend of a build configured without it (SLTUNE_WITH_LIBCAMERA
// OFF, or libcamera-dev not found): the same functions, each a clear error, so
// that "libcamera:..." rig specs still parse and name what is missing.
#include <memory>
#include <string>
#include <vector>

#include "sltune/devices/hw/camera.h"

namespace sltune::devices::hw {

namespace {

core::Status LibcameraIsOff() {
  return core::FailedPrecondition(
      "libcamera: this build has no libcamera backend (configured with SLTUNE_WITH_LIBCAMERA=OFF; "
      "install "
      "libcamera-dev and configure with -DSLTUNE_WITH_LIBCAMERA=ON)");
}

}  // namespace

core::StatusOr<std::vector<std::string>> ListLibcameraCameras() { return LibcameraIsOff(); }

core::StatusOr<std::unique_ptr<Camera>> OpenLibcameraCamera(const std::string& /*id*/) {
  return LibcameraIsOff();
}

}  // namespace sltune::devices::hw
