#include "sltune/testing/small_board.h"

#include <fstream>
#include <stdexcept>

#include "sltune/testing/files.h"

namespace sltune::testing {

nlohmann::json SmallBoardScene() {
  const std::filesystem::path preset = SLTUNE_BOARD_PRESET;
  nlohmann::json scene =
      nlohmann::json::parse(ReadText(preset), nullptr, /*allow_exceptions=*/false);
  if (!scene.is_object())
    throw std::runtime_error("cannot read the board preset " + preset.string());
  scene["camera"]["width"] = 160;
  scene["camera"]["height"] = 120;
  scene["camera"]["fx"] = 150;
  scene["camera"]["fy"] = 150;
  scene["projector"]["columns"] = 256;
  scene["projector"]["rows"] = 192;
  scene["projector"]["fx"] = 212.5;
  scene["projector"]["fy"] = 212.5;
  return scene;
}

std::string WriteSceneFile(const std::filesystem::path& path, const nlohmann::json& scene) {
  std::ofstream(path) << scene.dump(2);
  return "sim:" + path.string();
}

}  // namespace sltune::testing
