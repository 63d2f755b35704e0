// DiscoverCameras: every camera backend's list, one table.
#include "sltune/devices/hw/discovery.h"

#include <initializer_list>

#include "sltune/devices/hw/camera.h"

namespace sltune::devices::hw {

namespace {

std::string Joined(std::initializer_list<std::string> parts) {
  std::string out;
  for (const std::string& part : parts)
    if (!part.empty()) out += (out.empty() ? "" : ", ") + part;
  return out;
}

}  // namespace

CameraDiscovery DiscoverCameras() {
  CameraDiscovery out;
  if (auto genicam = ListGenicamCameras(); genicam.ok()) {
    for (const GenicamDeviceInfo& info : *genicam)
      out.cameras.push_back({"genicam", info.id,
                             Joined({info.vendor + " " + info.model, info.protocol, info.address,
                                     info.serial.empty() ? "" : "serial " + info.serial})});
  } else {
    out.notes.push_back(genicam.status().message());
  }
  for (const std::string& device : ListV4l2Devices()) out.cameras.push_back({"v4l2", device, "V4L2 device"});
  if (auto libcamera = ListLibcameraCameras(); libcamera.ok()) {
    for (const std::string& id : *libcamera) out.cameras.push_back({"libcamera", id, "libcamera camera"});
  } else {
    out.notes.push_back(libcamera.status().message());
  }
  return out;
}

}  // namespace sltune::devices::hw
