// Internal: the process's one libcamera CameraManager (a second one aborts
// the process, so every libcamera user in sltune goes through here).
#pragma once

#include <libcamera/camera_manager.h>

#include "sltune/core/status.h"

namespace sltune::devices::hw::internal {

// Started on first use, stopped when the process exits. Error: the manager
// would not start (the message says why).
core::StatusOr<libcamera::CameraManager*> LibcameraManager();

}  // namespace sltune::devices::hw::internal
