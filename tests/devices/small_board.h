// Test helper shared by the devices tests: the small board
// (sltune/testing/small_board.h, the board preset at a quarter of its size)
// as a virtual rig, fast enough for unit tests.
#pragma once

#include <memory>

#include "sltune/devices/rig.h"
#include "sltune/devices/sim/scene.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/testing/small_board.h"

namespace sltune::devices {

inline std::unique_ptr<Rig> SmallBoard() {
  auto scene = sim::ParseScene(sltune::testing::SmallBoardScene().dump(), "the small board");
  if (!scene.ok()) return nullptr;
  auto rig = sim::CreateVirtualRig(*scene, "sim:small-board");
  if (!rig.ok()) return nullptr;
  return std::move(*rig);
}

}  // namespace sltune::devices
