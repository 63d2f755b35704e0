// What scores a scan or a decode on the virtual rig (evaluation code and
// tests only, never the optimiser, as TruthOf): the simulator's truth where it
// is valid, and the scene's own geometry as a calibration.
#pragma once

#include "sltune/core/status.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/scene.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/board.h"
#include "sltune/scan/calibration.h"

namespace sltune::devices::sim {

// `truth` with column, row and depth NaN wherever valid is 0 (a surface not
// lit by the projector, or outside its frame): the only pixels a score may
// compare with. The one home of that mask for the daemon's Scan and Evaluate
// and the doc generators.
SimTruth MaskedToValid(SimTruth truth);

// TruthOf(rig, pose), masked to its valid pixels.
core::StatusOr<SimTruth> ValidTruthOf(const Rig& rig, int pose = -1);

// The scene's camera and projector as a calibration (no distortion and no
// poses: the virtual rig has none), e.g. to triangulate through the true
// geometry and measure a fitted calibration's share of a depth error.
scan::Calibration TrueCalibration(const Scene& scene, const scan::BoardSpec& board = {});

}  // namespace sltune::devices::sim
