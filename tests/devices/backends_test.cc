// The optional hardware backends (SLTUNE_WITH_LIBCAMERA, SLTUNE_WITH_X11,
// SLTUNE_WITH_GENICAM):
// a build without one still links its functions, which refuse with
// FAILED_PRECONDITION naming the option; a build with one never says so.
// Each tree checks the branch it was configured with (CI builds both).
#include "sltune/devices/backends.h"

#include <gtest/gtest.h>

#include <string>

#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/screen_camera.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw {
namespace {

using core::StatusCode;

bool NamesOption(const core::Status& status, const std::string& option) {
  return status.message().find(option) != std::string::npos;
}

TEST(HardwareBackends, LibcameraIsThereOrRefusesNamingItsOption) {
  const auto ids = ListLibcameraCameras();
  const auto camera = OpenLibcameraCamera("sltune-no-such-camera");
  ASSERT_FALSE(camera.ok());
  if (kWithLibcamera) {
    EXPECT_TRUE(ids.ok()) << ids.status().ToString();
    EXPECT_FALSE(NamesOption(camera.status(), "SLTUNE_WITH_LIBCAMERA"))
        << camera.status().ToString();
  } else {
    ASSERT_FALSE(ids.ok());
    EXPECT_EQ(ids.status().code(), StatusCode::kFailedPrecondition);
    EXPECT_EQ(camera.status().code(), StatusCode::kFailedPrecondition);
    EXPECT_TRUE(NamesOption(camera.status(), "SLTUNE_WITH_LIBCAMERA=ON"))
        << camera.status().ToString();
  }
}

TEST(HardwareBackends, GenicamIsThereOrRefusesNamingItsOption) {
  const auto camera = OpenGenicamCamera("sltune-no-such-genicam-camera");
  ASSERT_FALSE(camera.ok());
  if (kWithGenicam) {
    EXPECT_FALSE(NamesOption(camera.status(), "SLTUNE_WITH_GENICAM")) << camera.status().ToString();
    EXPECT_EQ(camera.status().code(), StatusCode::kNotFound) << camera.status().ToString();
  } else {
    EXPECT_EQ(ListGenicamCameras().status().code(), StatusCode::kFailedPrecondition);
    EXPECT_EQ(camera.status().code(), StatusCode::kFailedPrecondition);
    EXPECT_TRUE(NamesOption(camera.status(), "SLTUNE_WITH_GENICAM=ON")) << camera.status().ToString();
  }
  // The spec parses either way; opening names the missing camera or the option.
  const auto rig = CreateRig("genicam:sltune-no-such-genicam-camera?trigger=software");
  ASSERT_FALSE(rig.ok());
  EXPECT_NE(rig.status().message().find(kWithGenicam ? "sltune-no-such-genicam-camera" : "SLTUNE_WITH_GENICAM"),
            std::string::npos)
      << rig.status().ToString();
}

TEST(HardwareBackends, X11IsThereOrRefusesNamingItsOption) {
  ProjectorSettings settings;
  settings.display = ":1987";  // no server there either way
  const auto projector = OpenX11Projector(settings);
  const auto screen = GrabScreen(":1987", {});
  const auto camera = OpenScreenCamera(":1987", {});
  ASSERT_FALSE(projector.ok());
  ASSERT_FALSE(screen.ok());
  ASSERT_FALSE(camera.ok());
  for (const core::Status* status : {&projector.status(), &screen.status(), &camera.status()}) {
    if (kWithX11) {
      EXPECT_FALSE(NamesOption(*status, "SLTUNE_WITH_X11")) << status->ToString();
    } else {
      EXPECT_EQ(status->code(), StatusCode::kFailedPrecondition);
      EXPECT_TRUE(NamesOption(*status, "SLTUNE_WITH_X11=ON")) << status->ToString();
    }
  }
}

// A v4l2 rig needs the projector window; a replay rig needs neither backend.
TEST(HardwareBackends, RigSpecsParseWithoutTheBackends) {
  EXPECT_TRUE(ScreenRect::Parse("1920x1080+1920+0").ok());
  EXPECT_EQ(ScreenRect::Parse("1920x1080+1920+0")->ToString(), "1920x1080+1920+0");
  const auto replay = CreateRig("replay:/sltune-no-such-folder");
  ASSERT_FALSE(replay.ok());
  EXPECT_FALSE(NamesOption(replay.status(), "SLTUNE_WITH_")) << replay.status().ToString();
}

}  // namespace
}  // namespace sltune::devices::hw
