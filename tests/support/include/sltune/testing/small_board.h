// The small calibration board the tests run on: the board preset
// (devices/sim/presets/board.json) at a quarter of its size, a 160 x 120
// camera and N = 256 columns, so that an iteration takes milliseconds and a
// session of hundreds of iterations a few seconds.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

namespace sltune::testing {

// The scene as JSON, read from the preset in the source tree each call (tests
// change fields of their copy). Throws std::runtime_error when the preset
// cannot be read or parsed.
nlohmann::json SmallBoardScene();

// Writes `scene` to `path` and returns the rig spec that names it ("sim:PATH").
std::string WriteSceneFile(const std::filesystem::path& path,
                           const nlohmann::json& scene = SmallBoardScene());

}  // namespace sltune::testing
