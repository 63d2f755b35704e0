// devices::CreateRig: the one place that turns a rig spec into a rig.
#include <array>

#include "rig_factories.h"
#include "sltune/core/shown.h"
#include "sltune/devices/checked_files.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices {

core::StatusOr<std::unique_ptr<Rig>> CreateRig(std::string_view spec, const RigOpenOptions& options) {
  if (spec.starts_with("sim:")) {
    auto parsed = sim::ParseSimSpec(spec);
    if (!parsed.ok()) return parsed.status();
    const sim::VirtualRigOptions sim_options{parsed->rate_hz, options.cancellation};
    if (!options.checked) return sim::CreateVirtualRig(parsed->scene, sim_options, std::string(spec));
    // From the bytes the opener checked: the path is not opened again.
    auto scene = sim::ParseCheckedSceneFile(parsed->scene, *options.checked);
    if (!scene.ok()) return scene.status();
    auto rig = sim::CreateVirtualRig(*scene, std::string(spec), sim_options);
    if (!rig.ok())
      return core::Status(rig.status().code(), "scene file " +
                                                   core::Shown(parsed->scene, core::kMaxShownRigSpecBytes) +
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
