// devices::CreateRig: the one place that turns a rig spec into a rig.
#include <array>

#include "rig_factories.h"
#include "sltune/core/shown.h"
#include "sltune/devices/checked_files.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices {

core::StatusOr<std::unique_ptr<Rig>> CreateRig(std::string_view spec, const RigOpenOptions& options) {
  constexpr std::string_view kSim = "sim:";
  if (spec.starts_with(kSim)) {
    const std::string_view what = spec.substr(kSim.size());
    if (what.empty())
      return core::InvalidArgument("rig spec 'sim:' names no scene: use sim:PRESET (" + sim::PresetNameList() +
                                   ") or sim:PATH.json");
    if (!options.checked) return sim::CreateVirtualRig(what);
    // From the bytes the opener checked: the path is not opened again.
    auto scene = sim::ParseCheckedSceneFile(what, *options.checked);
    if (!scene.ok()) return scene.status();
    auto rig = sim::CreateVirtualRig(*scene, std::string(spec));
    if (!rig.ok())
      return core::Status(rig.status().code(), "scene file " +
                                                   core::Shown(what, core::kMaxShownRigSpecBytes) +
                                                   ": " + rig.status().message());
    return rig;
  }
  constexpr std::array<std::string_view, 4> kHardware = {"libcamera:", "v4l2:", "genicam:", "replay:"};
  for (std::string_view kind : kHardware)
    if (spec.starts_with(kind)) return internal::CreateHardwareRig(spec, options);
  if (spec.starts_with("remote:")) return internal::CreateRemoteRig(spec, options);
  return core::InvalidArgument("unknown rig spec " + core::Shown(spec, core::kMaxShownRigSpecBytes) +
                               "; accepted: sim:PRESET (" + sim::PresetNameList() +
                               "), sim:PATH.json, libcamera:CAMERA, v4l2:DEVICE, genicam:DEVICE_ID, replay:FOLDER, remote:HOST:PORT");
}

}  // namespace sltune::devices
