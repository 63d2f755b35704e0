// A virtual rig seen through the real GigE Vision stack, for the session
// test and the GenICam benchmark: a projector stand-in hands each frame it
// is shown to a virtual rig (capturing it there, one pattern), an in-process
// Aravis fake camera streams that rig's image over GVSP on loopback as Mono8
// (the virtual cameras' own 8 bits: nothing is lost in the format), and the
// GenICam camera takes it by software trigger into a projector-camera rig
// (code=0: the virtual scene shows no strip of ours; settle 0: a triggered
// frame is never mid-transition). Column and row frames (the projector
// draws rows over its whole width). The virtual rig is a black box: only its
// Rig interface is used.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "fake_gv_camera.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw::testing {

struct VirtualGenicamRig {
  std::unique_ptr<Rig> renderer;  // the virtual rig, held by "renderer"
  std::unique_ptr<InProcessFakeCamera> fake;
  std::unique_ptr<Rig> rig;       // genicam:Aravis-Fake-...
  // The renderer's scripted pose from now on (-1: as it stands), as a person
  // moves the board between calibration poses; the rig itself has no poses.
  std::function<void(int pose)> set_pose;
  ~VirtualGenicamRig();           // the rig before the camera it reads, the renderer last
};

// `lost_ratio`: GVSP packets the fake camera drops, [0, 1].
core::StatusOr<std::unique_ptr<VirtualGenicamRig>> MakeVirtualGenicamRig(std::unique_ptr<Rig> renderer,
                                                                         double lost_ratio = 0);

}  // namespace sltune::devices::hw::testing
