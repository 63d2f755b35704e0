// Hardware rig specs (docs/devices.md, "Hardware rigs"):
//
//   libcamera:CAMERA?display=:0&screen=1920x1080+1920+0&width=1280&height=720&exposure=8000&gain=1
//   v4l2:/dev/video0?display=:0&screen=1920x1080+1920+0&format=YUYV&exposure=300
//   genicam:Basler-21234567?display=:0&format=Mono12&exposure=8000&gain=0&trigger=software
//   replay:FOLDER?columns=1024&bits=12&loop=1
//
// The part before '?' names the camera (a libcamera id or index, a V4L2 path
// or index, a GenICam device id, a folder); the query holds key=value fields separated by '&'.
// Unknown keys and bad values are refused naming the field.
#pragma once

#include <string>
#include <string_view>

#include "sltune/core/status.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/projector_camera_rig.h"

namespace sltune::devices::hw {

struct HardwareRigSpec {
  std::string kind;    // "libcamera", "v4l2", "genicam", "replay"
  std::string source;  // camera id / device / folder
  CameraSettings camera;
  GenicamOptions genicam;            // genicam only (its gain is there, in the camera's units)
  ProjectorSettings projector;       // libcamera, v4l2 and genicam only
  ProjectorCameraRigOptions rig;     // libcamera, v4l2 and genicam only (rig.columns also for replay)
  ReplayOptions replay;              // replay only
  int replay_rows = 768;             // replay only: the projector rows Describe() reports
};

core::StatusOr<HardwareRigSpec> ParseHardwareRigSpec(std::string_view spec);

}  // namespace sltune::devices::hw
