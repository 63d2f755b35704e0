// Scene files nested 10^5 and 10^6 levels deep (issue 27): ParseScene refuses
// them at core::kMaxJsonDepth, naming the position, wherever the depth is.
#include <gtest/gtest.h>

#include <string>

#include "sltune/devices/sim/scene.h"

namespace sltune::devices::sim {
namespace {

TEST(SceneDepth, DeepNestingIsRefusedAtTheBound) {
  for (const std::size_t levels : {std::size_t(100000), std::size_t(1000000)}) {
    const std::string deep = std::string(levels, '[') + std::string(levels, ']');
    for (const std::string& text :
         {deep, R"({"camera": )" + deep + "}", R"({"objects": [)" + deep + "]}"}) {
      const auto scene = ParseScene(text, "deep.json", "");
      ASSERT_FALSE(scene.ok());
      EXPECT_NE(scene.status().message().find("deep.json: not valid JSON at line 1"),
                std::string::npos)
          << scene.status().message();
      EXPECT_NE(scene.status().message().find("nested deeper than 64 levels"), std::string::npos);
    }
  }
}

TEST(SceneDepth, AWrongStructureIsShownByItsSizeNotItsText) {
  const auto scene = ParseScene(R"({"ambient": [1, 2, 3]})", "s.json", "");
  ASSERT_FALSE(scene.ok());
  EXPECT_NE(scene.status().message().find("an array of 3 items"), std::string::npos)
      << scene.status().message();
}

}  // namespace
}  // namespace sltune::devices::sim
