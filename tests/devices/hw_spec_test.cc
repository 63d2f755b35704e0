// Hardware rig specs: every field, and errors that name the field.
#include <gtest/gtest.h>

#include "sltune/devices/hw/rig_spec.h"

namespace sltune::devices::hw {
namespace {

using core::StatusCode;

TEST(HwRigSpec, ParsesEveryDeviceField) {
  auto spec = ParseHardwareRigSpec(
      "v4l2:/dev/video2?display=:1&screen=1920x1080+1920+0&depth=10&columns=1024&code=24&code_bits=10&settle=2"
      "&retries=5&latency=3&max_latency=40&flashes=7&width=1280&height=720&format=YUYV&exposure=8000&gain=2.5"
      "&record=/tmp/frames");
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  EXPECT_EQ(spec->kind, "v4l2");
  EXPECT_EQ(spec->source, "/dev/video2");
  EXPECT_EQ(spec->projector.display, ":1");
  EXPECT_EQ(spec->projector.screen.width, 1920);
  EXPECT_EQ(spec->projector.screen.height, 1080);
  EXPECT_EQ(spec->projector.screen.x, 1920);
  EXPECT_EQ(spec->projector.screen.y, 0);
  EXPECT_EQ(spec->projector.bit_depth, 10);
  EXPECT_EQ(spec->rig.columns, 1024);
  EXPECT_EQ(spec->rig.code_rows, 24);
  EXPECT_EQ(spec->rig.code_bits, 10);
  EXPECT_EQ(spec->rig.settle_frames, 2);
  EXPECT_EQ(spec->rig.retries, 5);
  EXPECT_EQ(spec->rig.latency_frames, 3);
  EXPECT_EQ(spec->rig.max_latency_frames, 40);
  EXPECT_EQ(spec->rig.flashes, 7);
  EXPECT_EQ(spec->rig.record_folder, "/tmp/frames");
  EXPECT_EQ(spec->rig.kind, "v4l2");
  EXPECT_EQ(spec->camera.width, 1280);
  EXPECT_EQ(spec->camera.height, 720);
  EXPECT_EQ(spec->camera.pixel_format, "YUYV");
  EXPECT_EQ(spec->camera.exposure_us, 8000);
  EXPECT_EQ(spec->camera.gain, 2.5);
}

TEST(HwRigSpec, DefaultsAndOtherKinds) {
  auto plain = ParseHardwareRigSpec("libcamera:/base/soc/i2c0mux/i2c@1/imx219@10");
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  EXPECT_EQ(plain->source, "/base/soc/i2c0mux/i2c@1/imx219@10");
  EXPECT_EQ(plain->projector.display, "");
  EXPECT_EQ(plain->projector.screen.width, 0);  // the whole screen
  EXPECT_EQ(plain->projector.bit_depth, 8);
  EXPECT_EQ(plain->rig.latency_frames, -1);     // measured
  EXPECT_EQ(plain->rig.code_rows, 16);
  EXPECT_EQ(plain->camera.exposure_us, 0);      // the camera's own
  EXPECT_TRUE(plain->rig.Check().ok());
  auto automatic = ParseHardwareRigSpec("libcamera:0?latency=auto");
  ASSERT_TRUE(automatic.ok());
  EXPECT_EQ(automatic->rig.latency_frames, -1);

  auto replay = ParseHardwareRigSpec("replay:/data/run1?columns=512&rows=400&bits=12&loop=1");
  ASSERT_TRUE(replay.ok()) << replay.status().ToString();
  EXPECT_EQ(replay->source, "/data/run1");
  EXPECT_EQ(replay->rig.columns, 512);
  EXPECT_EQ(replay->replay_rows, 400);
  EXPECT_EQ(replay->replay.bit_depth, 12);
  EXPECT_TRUE(replay->replay.loop);
  auto replay_default = ParseHardwareRigSpec("replay:/data/run1");
  ASSERT_TRUE(replay_default.ok());
  EXPECT_EQ(replay_default->rig.columns, 1024);
}

// Each bad spec is refused with INVALID_ARGUMENT and a message containing `needle`.
TEST(HwRigSpec, ErrorsNameTheField) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"v4l2:", "names no device"},
      {"libcamera:?width=10&height=10", "names no camera"},
      {"replay:", "names no folder"},
      {"v4l2:0?exposure=fast", "field 'exposure': 'fast' is not a number"},
      {"v4l2:0?exposure=-5", "field 'exposure'"},
      {"v4l2:0?gain=0", "field 'gain'"},
      {"v4l2:0?width=640", "field 'height'"},
      {"v4l2:0?screen=1920x1080", "field 'screen'"},
      {"v4l2:0?screen=1920x1080-5+0", "field 'screen'"},
      {"v4l2:0?depth=12", "field 'depth'"},
      {"v4l2:0?depth=9", "field 'depth': must be 8 or 10"},
      {"v4l2:0?settle=99", "field 'settle': 99 is outside [0, 30]"},
      {"v4l2:0?latency=soon", "field 'latency': 'soon' is not an integer"},
      {"v4l2:0?flashes=4", "field 'flashes'"},
      {"v4l2:0?columns=4", "field 'columns'"},
      {"v4l2:0?exposur=100", "field 'exposur': unknown for v4l2 rigs"},
      {"v4l2:0?display", "field 'display': has no value"},
      {"v4l2:0?code=8&code=9", "field 'code': given twice"},
      {"replay:/x?display=:0", "field 'display': unknown for replay rigs"},
      {"replay:/x?loop=maybe", "field 'loop'"},
  };
  for (const auto& [text, needle] : cases) {
    auto spec = ParseHardwareRigSpec(text);
    ASSERT_FALSE(spec.ok()) << text;
    EXPECT_EQ(spec.status().code(), StatusCode::kInvalidArgument) << text;
    EXPECT_NE(spec.status().message().find(needle), std::string::npos)
        << text << " -> " << spec.status().message() << " (wanted '" << needle << "')";
  }
}

TEST(HwRigSpec, GenicamFields) {
  auto spec = ParseHardwareRigSpec(
      "genicam:Basler-21234567?display=:0&format=Mono12p&exposure=16667&gain=-1.5&black_level=4&trigger=hardware:Line1"
      "&packet_size=8192&packet_resend=0&frame_timeout=500&max_discards=20&reconnect=7.5&code=0");
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  EXPECT_EQ(spec->kind, "genicam");
  EXPECT_EQ(spec->source, "Basler-21234567");
  EXPECT_EQ(spec->rig.kind, "genicam");
  EXPECT_EQ(spec->camera.pixel_format, "Mono12p");
  EXPECT_EQ(spec->camera.exposure_us, 16667);
  EXPECT_EQ(spec->camera.gain, 0);  // GenICam's gain is the camera's units, not a factor:
  EXPECT_EQ(spec->genicam.gain, -1.5);
  EXPECT_EQ(spec->genicam.black_level, 4);
  EXPECT_EQ(spec->genicam.trigger, GenicamOptions::Trigger::kHardware);
  EXPECT_EQ(spec->genicam.trigger_line, "Line1");
  EXPECT_EQ(GenicamTriggerName(spec->genicam), "hardware:Line1");
  EXPECT_EQ(spec->genicam.packet_size, 8192);
  EXPECT_FALSE(spec->genicam.packet_resend);
  EXPECT_EQ(spec->genicam.frame_timeout_ms, 500);
  EXPECT_EQ(spec->genicam.max_discards, 20);
  EXPECT_EQ(spec->genicam.reconnect_s, 7.5);
  auto plain = ParseHardwareRigSpec("genicam:Aravis-Fake-GV01?packet_size=auto");
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  EXPECT_EQ(plain->genicam.trigger, GenicamOptions::Trigger::kSoftware);
  EXPECT_EQ(plain->genicam.packet_size, 0);
  EXPECT_FALSE(plain->genicam.gain.has_value());
  EXPECT_TRUE(plain->genicam.packet_resend);
  EXPECT_EQ(plain->genicam.reconnect_s, 30);
  EXPECT_EQ(ParseHardwareRigSpec("genicam:X?trigger=free")->genicam.trigger, GenicamOptions::Trigger::kFree);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"genicam:", "names no camera (genicam:DEVICE_ID"},
      {"genicam:X?trigger=line1", "field 'trigger': 'line1' is not software, free or hardware:LINE"},
      {"genicam:X?trigger=hardware:", "field 'trigger'"},
      {"genicam:X?packet_size=100", "field 'packet_size': 100 is outside [576, 16384]"},
      {"genicam:X?frame_timeout=1", "field 'frame_timeout'"},
      {"genicam:X?max_discards=101", "field 'max_discards'"},
      {"genicam:X?reconnect=3601", "field 'reconnect': 3601 is outside [0, 3600]"},
      {"genicam:X?gain=loud", "field 'gain': 'loud' is not a number"},
      {"genicam:X?black_level=nan", "field 'black_level'"},
      {"v4l2:0?trigger=software", "field 'trigger': unknown for v4l2 rigs"},
  };
  for (const auto& [text, needle] : cases) {
    auto bad = ParseHardwareRigSpec(text);
    ASSERT_FALSE(bad.ok()) << text;
    EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument) << text;
    EXPECT_NE(bad.status().message().find(needle), std::string::npos)
        << text << " -> " << bad.status().message() << " (wanted '" << needle << "')";
  }
}

TEST(HwRigSpec, ScreenRectangles) {
  auto rect = ScreenRect::Parse("800x600+10+20");
  ASSERT_TRUE(rect.ok());
  EXPECT_EQ(rect->ToString(), "800x600+10+20");
  for (const char* bad : {"", "800x600", "800x600+10", "0x600+0+0", "800x600+10+20junk", "axb+1+2"})
    EXPECT_FALSE(ScreenRect::Parse(bad).ok()) << bad;
}

}  // namespace
}  // namespace sltune::devices::hw
