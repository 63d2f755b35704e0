// Internal: the factories CreateRig() dispatches to, one per family of rig.
#pragma once

#include <memory>
#include <string_view>

#include "sltune/devices/rig.h"

namespace sltune::devices::internal {

// A projector window and a camera on this host: "libcamera:...", "v4l2:...",
// "genicam:...", "replay:..." (devices/src/hw/). With options.checked holding a replay
// folder, the replay reads that descriptor, not the spec's path; a GenICam camera's
// reconnect waits end at options.cancellation.
core::StatusOr<std::unique_ptr<Rig>> CreateHardwareRig(std::string_view spec, const RigOpenOptions& options = {});

// A rig served by sltune-agent on another host: "remote:HOST:PORT" (devices/src/remote/).
core::StatusOr<std::unique_ptr<Rig>> CreateRemoteRig(std::string_view spec, const RigOpenOptions& options);

}  // namespace sltune::devices::internal
