// The X11 backend of a build configured without it (SLTUNE_WITH_X11 OFF, or
// libx11-dev not found): the projector window and the screen camera, each a
// clear error. Replay rigs and the virtual rig need no projector and work.
#include <memory>
#include <string>

#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/screen_camera.h"

namespace sltune::devices::hw {

namespace {

core::Status X11IsOff(const std::string& what) {
  return core::FailedPrecondition(
      what +
      ": this build has no X11 backend (configured with SLTUNE_WITH_X11=OFF; install "
      "libx11-dev and configure with -DSLTUNE_WITH_X11=ON)");
}

}  // namespace

core::StatusOr<std::unique_ptr<Projector>> OpenX11Projector(const ProjectorSettings& /*settings*/) {
  return X11IsOff("projector");
}

core::StatusOr<ScreenPixels> GrabScreen(const std::string& /*display*/,
                                        const ScreenRect& /*rect*/) {
  return X11IsOff("screen grab");
}

core::StatusOr<std::unique_ptr<Camera>> OpenScreenCamera(const std::string& /*display*/,
                                                         const ScreenRect& /*rect*/,
                                                         const ScreenCameraOptions& /*options*/) {
  return X11IsOff("screen camera");
}

}  // namespace sltune::devices::hw
