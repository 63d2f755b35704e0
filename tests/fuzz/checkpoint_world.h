// The world of the checkpoint harness and of its seed corpus
// (make_checkpoint_seeds.cc): K = 4, N = 16, an 8 x 6 plane camera.
#pragma once

#include "core/test_world.h"
#include "sltune/core/tuning.h"

namespace sltune::fuzz {

inline core::SessionSpec CheckpointSpec() {
  core::SessionSpec spec;
  spec.num_patterns = 4;
  spec.iterations = 40;
  spec.jacobian_interval = 2;
  spec.ground_truth_interval = 3;
  spec.seed = 7;
  return spec;
}

inline testing::PlaneSystem CheckpointSystem() { return testing::PlaneSystem(8, 6, 16); }

}  // namespace sltune::fuzz
